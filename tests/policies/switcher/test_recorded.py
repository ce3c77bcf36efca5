"""Switcher episodes read back from real recordings (storage.recording), not a side channel."""

import time
from pathlib import Path

import numpy as np
import pytest

from policies.errors import DatasetError
from policies.switcher.recorded import switcher_episode_from_recording
from sim.robots.specs import get_robot_spec
from storage.recording import EpisodeMeta, EpisodeRecorder, StepRecord

SPEC = get_robot_spec("xarm7_ability")
# Articulation order differs from action order: the reader must map joints by name.
JOINTS = list(reversed(SPEC.arm_joint_names + SPEC.hand_joint_names)) + ["index_q2"]


def _step(i: int, source: str, trigger: str, points: bool = True) -> StepRecord:
    qpos = np.arange(len(JOINTS), dtype=np.float64) + i
    return StepRecord(
        episode_step=i, sim_time=i / 20, wall_time_ns=time.time_ns(), control_source=source,
        trigger=trigger, operator_seq=i, operator_client_time=None, operator_input=None,
        action=np.zeros(13), policy_proposal=None, switch_prob=None, policy_version=None,
        switcher_version=None, latency_ms=None, qpos=qpos, qvel=np.zeros_like(qpos),
        ee_pose=np.array([0.3, 0.0, 0.2, 1.0, 0.0, 0.0, 0.0]),
        object_poses={"box_00": np.array([0.45, 0.0, 0.03, 1.0, 0.0, 0.0, 0.0])},
        points=np.random.default_rng(i).normal(0.45, 0.01, (300, 3)) if points else None,
    )


def _record(path: Path, steps: list[StepRecord], extra: dict | None = None) -> Path:
    meta = EpisodeMeta(
        episode_id=path.stem, session_id="s", task="pick_place", env_id="TandemPickPlace-v1",
        robot="xarm7_ability", mode="assist-manual", control_mode="pd_joint_pos", control_hz=20.0,
        joint_names=JOINTS, reset_options={"object_id": "box_00"}, extra=extra or {},
    )
    with EpisodeRecorder(path, meta, fsync=False) as recorder:
        for step in steps:
            recorder.write(step)
        recorder.close("succeeded")
    return path


def test_the_manual_hand_over_is_the_switch_frame(tmp_path: Path) -> None:
    steps = [_step(i, "human", "manual") for i in range(40)]
    steps += [_step(i, "policy:grasp", "manual") for i in range(40, 100)]
    episode = switcher_episode_from_recording(_record(tmp_path / "ep1.mcap", steps), n_points=64)
    assert episode is not None
    assert episode.switch_frame == 40 and episode.n_frames == 40 + 26  # up to 25 frames after
    assert episode.points.shape == (66, 64, 3) and episode.control_dt == 0.05
    assert episode.object_id == "box_00" and episode.episode_id == "ep1"
    # Joint 0 in action order is joint1, stored at index 12 of the articulation order.
    expected = [JOINTS.index(n) for n in SPEC.arm_joint_names + SPEC.hand_joint_names]
    assert np.array_equal(episode.joint_q[3], np.asarray(expected, dtype=float) + 3)


def test_the_recorded_camera_pose_comes_with_the_episode(tmp_path: Path) -> None:
    from policies.switcher.features import DEFAULT_CAMERA_POSE

    steps = [_step(i, "human", "manual") for i in range(10)] + [_step(10, "policy:grasp", "manual")]
    old = switcher_episode_from_recording(_record(tmp_path / "old.mcap", steps))
    assert old is not None and np.allclose(old.camera_pose, DEFAULT_CAMERA_POSE)
    camera = {"eye": [1.05, -0.1, 0.6], "target": [0.5, 0.05, 0.0]}
    moved = switcher_episode_from_recording(
        _record(tmp_path / "new.mcap", steps, {"camera": camera}))
    assert moved is not None and np.allclose(moved.camera_pose[:3, 3], camera["eye"])
    forward = np.asarray(camera["target"]) - camera["eye"]
    assert np.allclose(moved.camera_pose[:3, 2], forward / np.linalg.norm(forward))
    with pytest.raises(DatasetError, match="camera"):
        switcher_episode_from_recording(
            _record(tmp_path / "bad.mcap", steps, {"camera": {"eye": 1}}))


def test_episodes_without_a_manual_switch_or_clouds_are_skipped(tmp_path: Path) -> None:
    only_human = [_step(i, "human", "manual") for i in range(20)]
    assert switcher_episode_from_recording(_record(tmp_path / "a.mcap", only_human)) is None
    by_switcher = only_human + [_step(i, "policy:grasp", "switcher") for i in range(20, 30)]
    assert switcher_episode_from_recording(_record(tmp_path / "b.mcap", by_switcher)) is None
    no_points = [_step(i, "human", "manual", points=False) for i in range(5)]
    no_points += [_step(5, "policy:grasp", "manual")]
    assert switcher_episode_from_recording(_record(tmp_path / "c.mcap", no_points)) is None


def test_episodes_are_found_through_the_index_and_the_object_store(tmp_path: Path) -> None:
    from policies.switcher.recorded import recorded_switcher_episodes
    from storage.db import (
        Database,
        create_episode,
        create_session,
        finish_episode,
        sqlite_url_for,
        upgrade_database,
    )
    from storage.objectstore import LocalObjectStore

    url = sqlite_url_for(tmp_path)
    upgrade_database(url)
    database, store = Database.open(url), LocalObjectStore(tmp_path / "objects")
    steps = [_step(i, "human", "manual") for i in range(12)]
    steps += [_step(i, "policy:grasp", "manual") for i in range(12, 20)]
    with database.transaction() as tx:
        for mode in ("assist-manual", "teleop"):
            session = create_session(tx, task="pick_place", robot="xarm7_ability", mode=mode)
            episode = create_episode(tx, session.id)
            key = f"recordings/{episode.id}.mcap"
            store.put_file(key, _record(tmp_path / f"{episode.id}.mcap", steps))
            finish_episode(tx, episode.id, status="succeeded", step_count=20, recording_key=key)
    episodes = recorded_switcher_episodes(database, store, task="pick_place", n_points=32)
    assert len(episodes) == 1  # the teleop episode is not a switcher example
    assert episodes[0].switch_frame == 12 and episodes[0].n_frames == 20
    # A held-out set is asked for by recording episode id; an id not stored is an error.
    wanted = [episodes[0].episode_id]
    again = recorded_switcher_episodes(database, store, n_points=32, episode_ids=wanted)
    assert [e.episode_id for e in again] == wanted
    with pytest.raises(DatasetError, match="1 of the 2 episodes"):
        recorded_switcher_episodes(database, store, n_points=32,
                                   episode_ids=[*wanted, "no-such-episode"])
    # What `tandem eval switcher` asks for a switcher trained on recordings: its held-out set.
    from policies.switcher.pipeline import held_out_episodes_of

    metadata = {"trained_on": {"source": "storage", "task": "pick_place"},
                "held_out_episode_ids": wanted}
    assert [e.episode_id for e in held_out_episodes_of(metadata, database, store)] == wanted
    with pytest.raises(DatasetError, match="needs the database"):
        held_out_episodes_of(metadata)
    # Storage without those recordings (a fresh server's, for the shipped switcher): the error
    # says where they were and how to get one's own.
    elsewhere = {"trained_on": {"source": "storage", "database": "sqlite:////lab/tandem.db"},
                 "held_out_episode_ids": ["recorded-elsewhere"]}
    with pytest.raises(DatasetError, match=r"1 of the 1 episodes.*sqlite:////lab/tandem\.db.*"
                                           r"tandem collect switcher"):
        held_out_episodes_of(elsewhere, database, store)
