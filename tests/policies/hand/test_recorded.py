"""Operator grasps read back from real recordings; their efforts and fingertip forces, which no
recording holds, recomputed by a one-step replay of the recorded states."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from policies.hand.recorded import GRASP_CLOSURE, grasp_segments, operator_sequences
from sim.scripted import ScriptedController
from storage.recording import EpisodeMeta, EpisodeRecorder, StepRecord
from storage.recording.env_state import flatten_env_state


def test_a_grasp_is_the_closing_into_a_held_closure_driven_by_the_operator() -> None:
    closure = np.array([0.2, 0.2, 0.3, 0.5, 0.7, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.9, 0.3, 0.2])
    operator = np.ones(len(closure), dtype=bool)
    assert grasp_segments(closure, operator, GRASP_CLOSURE, min_steps=5) == [(1, 13)]
    assert grasp_segments(closure, operator, GRASP_CLOSURE, min_steps=20) == []
    policy_drove = operator.copy()
    policy_drove[:8] = False  # a closure the operator did not command is not their grasp
    assert grasp_segments(closure, policy_drove, GRASP_CLOSURE, min_steps=5) == [(8, 13)]


def _record_scripted_grasp(cell, path: Path, seed: int, steps: int) -> Path:
    """A scripted grasp recorded as if an operator's hand had driven it (teleop)."""
    obs = cell.reset(seed)
    controller = ScriptedController(cell)
    meta = EpisodeMeta(
        episode_id=path.stem, session_id="s", task="pick_place", env_id="TandemPickPlace-v1",
        robot=cell.robot, mode="teleop", control_mode="pd_joint_pos", control_hz=20.0,
        joint_names=obs.joint_names, seed=seed,
        reset_options={"object_id": cell.env.target_spec.object_id})
    with EpisodeRecorder(path, meta, fsync=False) as recorder:
        for i in range(steps):
            action = controller.act(obs)
            state = flatten_env_state(cell.sim_state(), env_index=None)  # as the worker
            recorder.write(StepRecord(
                episode_step=i, sim_time=obs.sim_time, wall_time_ns=time.time_ns(),
                control_source="human", trigger="manual", operator_seq=i,
                operator_client_time=None, operator_input=None, action=action,
                policy_proposal=None, switch_prob=None, policy_version=None,
                switcher_version=None, latency_ms=None, qpos=obs.qpos, qvel=obs.qvel,
                ee_pose=obs.ee_pose, object_poses=dict(obs.objects), points=None,
                env_state=state))
            obs = cell.step(action)
        recorder.close("succeeded")
    return path


def test_the_operator_grasp_comes_back_with_recomputed_forces(workcell, tmp_path: Path) -> None:
    cell = workcell("pick_place")
    path = _record_scripted_grasp(cell, tmp_path / "teleop.mcap", seed=1, steps=190)
    sequences = operator_sequences(path, cell)
    assert len(sequences) == 1
    grasp = sequences[0]
    assert grasp.source == "operator" and grasp.object_id == cell.env.target_spec.object_id
    assert grasp.features.shape[1] == 6 + 10 + 5 and grasp.deltas.shape[1] == 6
    tip_forces = np.expm1(grasp.features[:, -5:])
    assert tip_forces.max() > 1.0  # the replayed steps touch the object
    # Labels are the recorded hand targets relative to the replayed joints.
    assert np.abs(grasp.deltas).max() < 2.5


def test_a_recording_of_another_robot_gives_nothing(workcell, tmp_path: Path) -> None:
    cell = workcell("pick_place", "panda")
    path = _record_scripted_grasp(cell, tmp_path / "panda.mcap", seed=0, steps=3)
    assert operator_sequences(path, workcell("pick_place")) == []
