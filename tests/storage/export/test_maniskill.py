"""The ManiSkill trajectory export, replayed by ManiSkill's own replay tool."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pytest

from storage.export.errors import ExportError
from storage.export.maniskill import export_maniskill
from storage.recording import EpisodeRecorder, StepRecord
from storage.recording.env_state import flatten_env_state
from storage.recording.step import EpisodeMeta


def _step(index: int, env: Any, action: np.ndarray, source: str, env_index: int | None
          ) -> StepRecord:
    robot = env.agent.robot
    return StepRecord(
        episode_step=index, sim_time=index / env.control_freq, wall_time_ns=time.time_ns(),
        control_source=source, trigger="manual", operator_seq=index, operator_client_time=None,
        operator_input=None, action=action, policy_proposal=None, switch_prob=None,
        policy_version=None, switcher_version=None, latency_ms=None,
        qpos=robot.get_qpos()[0].numpy().copy(), qvel=robot.get_qvel()[0].numpy().copy(),
        ee_pose=robot.pose.raw_pose[0].numpy().astype(np.float64),
        object_poses={}, points=None,
        # The state the action was chosen in (before it), as the server records it.
        env_state=flatten_env_state(env.get_state_dict(), env_index=env_index),
    )


def _record_live(path: Path, env: Any, meta: EpisodeMeta,
                 policy: Callable[[Any, int], np.ndarray], steps: int,
                 env_index: int | None = 0) -> bool:
    """Drive ``env`` with ``policy``, recording every step like a session worker does.

    ``env_index=None`` records states still batched, (1, D), as ``get_state_dict`` gives them.
    """
    env.reset(seed=meta.seed, options=meta.reset_options)
    recorder = EpisodeRecorder(path, meta)
    info: dict[str, Any] = {}
    for index in range(steps):
        action = policy(env, index).astype(np.float32)
        source = "human" if index < steps // 2 else "policy:task"
        recorder.write(_step(index, env, action, source, env_index))
        _, _, _, _, info = env.step(action)
    success = bool(info["success"])
    recorder.close("succeeded" if success else "failed",
                   final_env_state=flatten_env_state(env.get_state_dict(), env_index=env_index))
    return success


def _replay(h5: Path, capsys: pytest.CaptureFixture[str], **kwargs: object) -> str:
    from mani_skill.trajectory.replay_trajectory import Args, main

    main(Args(traj_path=str(h5), save_traj=True, **kwargs))
    return capsys.readouterr().out


def _push_cube_policy(env: Any, index: int) -> np.ndarray:
    """Scripted PushCube: get behind the cube, lower, push it along +x into the goal."""
    tcp = env.agent.tcp.pose.p[0].numpy()
    cube = env.obj.pose.p[0].numpy()
    behind = cube + np.array([-0.06, 0.0, 0.0])
    if index < 12:
        target = behind + np.array([0, 0, 0.05])
    elif index < 20:
        target = behind
    else:
        target = cube + np.array([0.10, 0.0, 0.0])
        target[2] = behind[2]
    return np.append(np.clip((target - tcp) / 0.1, -1, 1), -1.0)  # gripper closed


def test_maniskill_replays_a_successful_export_to_success(tmp_path: Path,
                                                         capsys: pytest.CaptureFixture[str]
                                                         ) -> None:
    import gymnasium as gym
    import mani_skill.envs  # noqa: F401 - registers PushCube-v1

    env_kwargs = {"obs_mode": "none", "sim_backend": "physx_cpu", "render_backend": "none"}
    meta = EpisodeMeta(
        episode_id="push", session_id="s", task="push_cube", env_id="PushCube-v1",
        robot="panda", mode="teleop", control_mode="pd_ee_delta_pos", control_hz=20,
        joint_names=[], seed=5, env_kwargs=env_kwargs, max_episode_steps=50)
    env = gym.make("PushCube-v1", control_mode="pd_ee_delta_pos", **env_kwargs)
    try:
        assert _record_live(tmp_path / "push.mcap", env.unwrapped, meta, _push_cube_policy, 40,
                            env_index=None)
    finally:
        env.close()
    h5 = tmp_path / "export" / "trajectories.h5"
    result = export_maniskill([tmp_path / "push.mcap"], h5)
    assert (result.episodes, result.with_env_states) == (1, 1)
    data = json.loads(h5.with_suffix(".json").read_text())
    assert data["env_info"]["env_id"] == "PushCube-v1"
    assert data["episodes"][0]["reset_kwargs"] == {"seed": 5}
    with h5py.File(h5) as f:
        assert f["traj_0/actions"].shape == (40, 4)
        assert f["traj_0/env_states/actors/cube"].shape == (41, 13)
        assert f["traj_0/tandem/control_source"][0] == b"human"

    out = _replay(h5, capsys)
    assert "Replayed 1 episodes, 1/1=100.00% demos saved" in out
    out = _replay(h5, capsys, use_env_states=True)
    assert "1/1=100.00%" in out


def test_tandem_task_replays_to_the_recorded_state(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    from sim.registry import env_id, register_all
    from sim.workcell import Workcell

    register_all()
    workcell = Workcell("pick_place", "xarm7_ability")
    env = workcell.env
    spec = workcell.spec
    rng = np.random.default_rng(0)
    start = workcell.reset(seed=3)
    base = np.concatenate([start.arm_q, start.hand_q])

    def wiggle(_: Any, index: int) -> np.ndarray:
        return np.clip(base + 0.05 * np.sin(index / 5) + 0.01 * rng.standard_normal(base.shape),
                       spec.action_lower, spec.action_upper)

    env_kwargs = {"robot_uids": spec.agent_uid, "obs_mode": "none", "reward_mode": "none",
                  "sim_backend": "physx_cpu", "render_backend": "none", "object_split": "train"}
    meta = EpisodeMeta(
        episode_id="wiggle", session_id="s", task="pick_place", env_id=env_id("pick_place"),
        robot="xarm7_ability", mode="teleop", control_mode="pd_joint_pos",
        control_hz=workcell.control_hz, joint_names=start.joint_names, seed=3,
        env_kwargs=env_kwargs)
    try:
        success = _record_live(tmp_path / "wiggle.mcap", env, meta, wiggle, 25)
        recorded_final = flatten_env_state(env.get_state_dict())
    finally:
        workcell.close()
    h5 = tmp_path / "wiggle.h5"
    export_maniskill([tmp_path / "wiggle.mcap"], h5)
    out = _replay(h5, capsys, allow_failure=True)
    assert "1/1=100.00%" in out
    replayed = h5.with_name("wiggle.none.pd_joint_pos.physx_cpu.h5")
    with h5py.File(replayed) as f:
        arm = f["traj_0/env_states/articulations/tandem_xarm7_ability"][-1]
        replay_success = bool(json.loads(replayed.with_suffix(".json").read_text())[
            "episodes"][0].get("success", False))
    np.testing.assert_allclose(arm, recorded_final["articulations/tandem_xarm7_ability"],
                               atol=1e-5)
    assert replay_success == success


def test_export_refuses_what_cannot_be_replayed(tmp_path: Path,
                                                make_recording: Callable[..., Path]) -> None:
    from storage.recording.synthetic import synthetic_meta

    no_seed = synthetic_meta("a")
    no_seed.seed = None
    recording = make_recording("a", 3, meta=no_seed)
    with pytest.raises(ExportError, match="seed"):
        export_maniskill([recording], tmp_path / "x.h5")
    with pytest.raises(ExportError, match=".h5"):
        export_maniskill([make_recording("b", 3)], tmp_path / "x.hdf")
    other = synthetic_meta("c")
    other.env_id = "TandemStack-v1"
    with pytest.raises(ExportError, match="differs"):
        export_maniskill([make_recording("b2", 3), make_recording("c", 3, meta=other)],
                         tmp_path / "y.h5")


def test_export_carries_the_index_ids_and_leaves_nothing_when_it_fails(
        tmp_path: Path, make_recording: Callable[..., Path],
        monkeypatch: pytest.MonkeyPatch) -> None:
    recordings = [make_recording("r0", 4), make_recording("r1", 5)]
    ids = ["0190f1a2-0000-7000-8000-00000000000a", "0190f1a2-0000-7000-8000-00000000000b"]
    result = export_maniskill(recordings, tmp_path / "ok" / "t.h5", episode_ids=ids)
    infos = [e["info"] for e in json.loads(result.json_path.read_text())["episodes"]]
    assert [i["tandem_episode_id"] for i in infos] == ids
    assert [i["tandem_recording_id"] for i in infos] == ["r0", "r1"]
    with pytest.raises(ExportError, match="1 episode ids for 2"):
        export_maniskill(recordings, tmp_path / "n.h5", episode_ids=ids[:1])

    import storage.export.maniskill as module

    def broken(*args: Any, **kwargs: Any) -> str:
        raise OSError("disk full")

    # Fails once the trajectory file is written, while writing the JSON beside it.
    monkeypatch.setattr(module.json, "dumps", broken)
    target = tmp_path / "new" / "deeper" / "t.h5"
    with pytest.raises(OSError, match="disk full"):
        export_maniskill(recordings, target)
    assert not (tmp_path / "new").exists()  # nor the directories it made for the export
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["ok", "r0.mcap", "r1.mcap"])
