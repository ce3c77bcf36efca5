"""Tiny task-policy data built in numpy, for tests that must run in seconds.

`tiny_demonstrations`: reaches whose arm moves each step by a motion that depends on where the
target is, and whose hand closes halfway through: a policy that learnt anything predicts the
motion's direction from the inputs. `record_tiny_storage`: a throwaway SQLite index and local
object store holding synthetic recordings (`storage.recording.synthetic`), as the server would
have written them, for the storage readers.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from policies.task.dataset import Demonstration
from policies.task.features import TaskFrame
from sim.robots.specs import get_robot_spec

if TYPE_CHECKING:
    from sim.workcell import Observation

SPEC = get_robot_spec("xarm7_ability")
N_ARM, N_HAND = len(SPEC.arm_joint_names), len(SPEC.hand_joint_names)
UPRIGHT = np.array([1.0, 0.0, 0.0, 0.0])
OPEN = np.array([-1.5, 0.2, 0.2, 0.2, 0.2, 0.1])
CLOSED = np.array([-1.5, 1.6, 1.6, 1.6, 1.6, 1.2])


def tiny_demonstration(rng: np.random.Generator, name: str, steps: int = 30,
                       points: bool = True) -> Demonstration:
    """One reach: the target's position sets the arm's motion; the hand closes at half-time."""
    target = np.array([rng.uniform(0.3, 0.5), rng.uniform(-0.2, 0.2), 0.03])
    box = np.array([rng.uniform(0.3, 0.5), rng.uniform(-0.2, 0.2), 0.01])
    motion = 0.02 * np.tanh(np.resize(np.concatenate([target[:2] - 0.4, box[:2] - 0.4]), N_ARM)
                            * 10.0)
    arm = np.asarray(SPEC.rest_arm_q, dtype=np.float64)
    frames, actions = [], []
    for t in range(steps):
        hand = OPEN if t < steps // 2 else CLOSED
        ee = np.concatenate([[0.3 + 0.01 * t, 0.0, 0.3 - 0.005 * t], UPRIGHT])
        cloud = target + rng.normal(0.0, 0.01, (100, 3)) if points else None
        frames.append(TaskFrame(arm.copy(), hand.copy(), ee,
                                {"cube": np.concatenate([target, UPRIGHT]),
                                 "box": np.concatenate([box, UPRIGHT])}, "cube", cloud))
        actions.append(np.concatenate([arm + motion, hand]))
        arm = arm + motion
    return Demonstration(name, "storage:teleop", "cube", frames, np.stack(actions))


def tiny_demonstrations(n: int = 10, seed: int = 0, points: bool = True) -> list[Demonstration]:
    """`n` reaches from `seed`."""
    rng = np.random.default_rng(seed)
    return [tiny_demonstration(rng, f"tiny-{seed}-{i}", points=points) for i in range(n)]


def record_tiny_storage(root: Path, episodes: int = 3, steps: int = 20,
                        statuses: tuple[str, ...] = ("succeeded",), mode: str = "teleop"
                        ) -> tuple[str, Path]:
    """(database URL, object store directory) holding `episodes` synthetic recordings per
    status, as a server of `mode` sessions would have indexed them."""
    from storage.db import (
        Database,
        create_episode,
        create_session,
        finish_episode,
        sqlite_url_for,
        upgrade_database,
    )
    from storage.objectstore import LocalObjectStore
    from storage.recording import EpisodeRecorder
    from storage.recording.synthetic import synthetic_meta, synthetic_step

    url = sqlite_url_for(root)
    upgrade_database(url)
    database, store = Database.open(url), LocalObjectStore(root / "store")
    rng = np.random.default_rng(0)
    try:
        with database.transaction() as tx:
            session = create_session(tx, task="pick_place", robot="xarm7_ability", mode=mode)
            for status in statuses:
                for _ in range(episodes):
                    episode = create_episode(tx, session.id)
                    meta = dataclasses.replace(
                        synthetic_meta(str(episode.id), control_hz=20.0), mode=mode,
                        joint_names=list(SPEC.action_joint_names))
                    path = root / f"{episode.id}.mcap"
                    with EpisodeRecorder(path, meta, fsync=False) as recorder:
                        for i in range(steps):
                            recorder.write(synthetic_step(i, rng, points=64, env_state=False))
                        recorder.close(status)
                    key = f"recordings/{episode.id}.mcap"
                    store.put_file(key, path)
                    finish_episode(tx, episode.id, status=status, step_count=steps,
                                   recording_key=key)
    finally:
        database.close()
    return url, root / "store"


def observation_of(frame: TaskFrame) -> Observation:
    """A workcell observation holding `frame`'s state (no simulator needed)."""
    from sim.workcell import Observation

    qpos = np.concatenate([frame.arm_q, frame.hand_q])
    return Observation(
        step=0, sim_time=0.0, joint_names=list(SPEC.action_joint_names), qpos=qpos,
        qvel=np.zeros_like(qpos), arm_q=np.asarray(frame.arm_q), hand_q=np.asarray(frame.hand_q),
        ee_pose=np.asarray(frame.ee_pose), objects=dict(frame.objects),
        target_object=frame.target, goal_pose=None, success=False, failure=None)
