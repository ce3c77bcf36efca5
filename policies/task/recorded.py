"""Task-policy demonstrations read back from storage: successful episodes recorded through the
server.

Episodes are found through the database index (task, robot, session mode, status ``succeeded``)
and their recordings fetched from the object store, as `policies.switcher.recorded` and
`policies.hand.recorded` do. Every step a human or a policy drove teaches: the action applied
at the step is the label, whoever chose it (in an assisted episode the grasp policy's grasp is
part of the demonstration, exactly as the robot executed it). Steps under ``hold`` (before the
operator's first input, while their input was stale) are left out: holding still there is the
server's safety rule, not the task's behaviour.

Joints are mapped by name (a recording lists the articulation's joints in its own order), the
target object by the recording's ``target_object`` (else the reset's ``object_id``); the targets
in force at a step are the previous step's action, whoever chose it (held steps included).
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from policies.errors import DatasetError
from policies.task.dataset import Demonstration
from policies.task.features import TaskFrame
from protocol.vocabulary import ControlSource
from sim.robots.specs import get_robot_spec

if TYPE_CHECKING:
    from storage.db import Database
    from storage.objectstore import ObjectStore

Progress = Callable[[str], None]
DEFAULT_MODES = ("teleop", "assist-manual", "assist-neural")
LEARNED_SOURCES = frozenset(s.value for s in ControlSource if s is not ControlSource.HOLD)


def _target_of(meta: Any, objects: dict[str, np.ndarray], path: str) -> str:
    target = meta.extra.get("target_object") or meta.reset_options.get("object_id")
    if target in objects:
        return str(target)
    if len(objects) == 1:
        return next(iter(objects))
    raise DatasetError(f"{path}: cannot tell the target among {sorted(objects)} (the recording "
                       f"names no target_object)")


def demonstration_from_recording(path: str | os.PathLike[str], task: str, robot: str
                                 ) -> Demonstration | None:
    """The demonstration in one recording; None if it is of another task or robot, or has no
    step a human or a policy drove."""
    from storage.recording import read_episode

    meta, steps, _ = read_episode(path)
    if meta.task != task or meta.robot != robot:
        return None
    spec = get_robot_spec(robot)
    try:
        arm = [meta.joint_names.index(n) for n in spec.arm_joint_names]
        hand = [meta.joint_names.index(n) for n in spec.hand_joint_names]
    except ValueError as exc:
        raise DatasetError(f"{path}: recording lacks a joint of {robot}: {exc}") from exc
    frames: list[TaskFrame] = []
    actions: list[np.ndarray] = []
    target: str | None = None
    command: np.ndarray | None = None  # the previous step's action: the targets in force
    for step in steps:
        action = np.asarray(step.action, dtype=np.float64)
        if step.control_source not in LEARNED_SOURCES:
            command = action
            continue
        objects = {k: np.asarray(v, dtype=np.float64) for k, v in step.object_poses.items()}
        target = target or _target_of(meta, objects, str(path))
        qpos = np.asarray(step.qpos, dtype=np.float64)
        frames.append(TaskFrame(qpos[arm], qpos[hand], np.asarray(step.ee_pose, np.float64),
                                objects, target, step.points, command))
        actions.append(action)
        command = action
    if not frames:
        return None
    if actions[0].shape != (spec.action_dim,):
        raise DatasetError(f"{path}: actions have shape {actions[0].shape}, {robot} takes "
                           f"({spec.action_dim},)")
    return Demonstration(meta.episode_id, f"storage:{meta.mode}",
                         str(meta.reset_options.get("object_id") or target or ""), frames,
                         np.stack(actions))


def recorded_demonstrations(database: Database, object_store: ObjectStore, task: str,
                            robot: str, modes: Sequence[str] = DEFAULT_MODES,
                            limit: int | None = None, progress: Progress | None = None
                            ) -> tuple[list[Demonstration], dict[str, Any]]:
    """The first `limit` (all: None) successful episodes of `modes` in storage, oldest first,
    as demonstrations; and a description of what was read (for the checkpoint's metadata)."""
    from storage.db import EpisodeFilter, EpisodeStatus, Excluded, list_episodes

    # A branch a rewind abandoned is not a demonstration (its successor, which starts at the
    # rewound-to state, is): said here although it is every filter's default.
    criteria = EpisodeFilter(task=task, robot=robot, status=(EpisodeStatus.SUCCEEDED,),
                             rewound=Excluded.OMIT, sort="started_at", limit=None)
    with database.read() as tx:
        rows = [(str(e.id), e.recording_key, e.mode, e.seed) for e in list_episodes(tx, criteria)
                if e.mode in modes and e.recording_key]
    rows = rows[:limit] if limit is not None else rows
    demos: list[Demonstration] = []
    with tempfile.TemporaryDirectory(prefix="tandem-task-") as tmp:
        for n, (episode_id, key, _mode, _seed) in enumerate(rows, start=1):
            assert key is not None
            local = object_store.get_file(key, Path(tmp) / f"{episode_id}.mcap")
            demo = demonstration_from_recording(local, task, robot)
            os.unlink(local)
            if demo is not None:
                demos.append(demo)
            if progress is not None and (n % 10 == 0 or n == len(rows)):
                progress(f"[policy] recordings read {n}/{len(rows)}: {len(demos)} demonstrations")
    by_mode: dict[str, int] = {}
    for _, _, mode, _ in rows:
        by_mode[mode] = by_mode.get(mode, 0) + 1
    return demos, {
        "source": "storage", "database": database.url, "task": task, "robot": robot,
        "modes": list(modes), "episodes": len(rows), "by_mode": by_mode,
        "seeds": sorted({int(s) for *_, s in rows if s is not None}),
        "episode_ids": [d.episode_id for d in demos]}
