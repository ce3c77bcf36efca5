"""Switcher episodes read back from storage: `assist-manual` recordings made through the server.

In an `assist-manual` episode the operator drives until they press "grasp"; from that step on
the recording says ``control_source == "policy:grasp"`` with ``trigger == "manual"``. That step
is the ground-truth switch frame. We keep the frames before it and at most `after_switch` frames
after it (the span where the soft label is non-zero), and stop at the end of the grasp segment.

Episodes are found through the database index (mode, task, robot) and their recordings fetched
from the object store, exactly as any other consumer of the data would.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable, Collection
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from policies.clouds import fixed_size_cloud
from policies.errors import DatasetError, PolicyInputError
from policies.switcher.dataset import SwitcherEpisode
from policies.switcher.features import camera_pose_of
from policies.switcher.labels import OUTER_WINDOW
from sim.robots.specs import get_robot_spec

if TYPE_CHECKING:
    from storage.db import Database
    from storage.objectstore import ObjectStore

ASSIST_MANUAL = "assist-manual"
GRASP_SOURCE = "policy:grasp"
Progress = Callable[[str], None]


def switcher_episode_from_recording(
    path: str | os.PathLike[str], n_points: int = 256, after_switch: int = OUTER_WINDOW
) -> SwitcherEpisode | None:
    """The switcher episode in one recording, or None if it never switched manually to the
    grasp policy or has steps without a point cloud."""
    from storage.recording import read_episode

    meta, steps, _ = read_episode(path)
    spec = get_robot_spec(meta.robot)
    try:
        index = [meta.joint_names.index(n) for n in spec.arm_joint_names + spec.hand_joint_names]
    except ValueError as exc:
        raise DatasetError(f"{path}: recording lacks a joint of {spec.name}: {exc}") from exc
    rng = np.random.default_rng(0)
    points: list[np.ndarray] = []
    joints: list[np.ndarray] = []
    poses: list[np.ndarray] = []
    switch: int | None = None
    for step in steps:
        if switch is None and step.control_source == GRASP_SOURCE and step.trigger == "manual":
            switch = len(points)
        if switch is not None and (step.control_source != GRASP_SOURCE
                                   or len(points) > switch + after_switch):
            break
        if step.points is None:
            return None
        try:
            points.append(fixed_size_cloud(step.points, n_points, rng=rng))
        except PolicyInputError:
            return None
        joints.append(np.asarray(step.qpos, dtype=np.float64)[index])
        poses.append(np.asarray(step.ee_pose, dtype=np.float64))
    if switch is None:
        return None
    object_id = str(meta.reset_options.get("object_id", ""))
    try:
        camera_pose = camera_pose_of(meta.extra.get("camera"))
    except PolicyInputError as exc:
        raise DatasetError(f"{path}: {exc}") from exc
    return SwitcherEpisode(
        episode_id=meta.episode_id,
        points=np.stack(points).astype(np.float32),
        joint_q=np.stack(joints),
        ee_pose=np.stack(poses),
        switch_frame=switch,
        control_dt=1.0 / meta.control_hz,
        object_id=object_id,
        source=f"recording:{Path(path).name}",
        camera_pose=camera_pose,
    )


def recorded_switcher_episodes(
    database: Database,
    object_store: ObjectStore,
    task: str | None = None,
    robot: str | None = None,
    limit: int | None = None,
    n_points: int = 256,
    progress: Progress | None = None,
    episode_ids: Collection[str] | None = None,
) -> list[SwitcherEpisode]:
    """Every ended `assist-manual` episode in the index (optionally of one task/robot) that
    switched to the grasp policy, read from its recording in the object store.

    `episode_ids` keeps only those (recording episode ids, as a checkpoint's
    ``held_out_episode_ids`` lists them), in that order: the held-out set of a trained model."""
    from storage.db import EpisodeFilter, EpisodeStatus, list_episodes

    # Every ended episode, whatever its outcome: the hand-over moment is the operator's choice
    # before the grasp, so an episode the operator ended (aborted) after it teaches as much.
    criteria = EpisodeFilter(
        task=task, robot=robot, mode=ASSIST_MANUAL,
        status=(EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED,
                EpisodeStatus.INTERRUPTED),
        sort="started_at", limit=limit,
    )
    with database.read() as tx:
        rows = [(str(e.id), e.recording_key) for e in list_episodes(tx, criteria)]
    episodes: list[SwitcherEpisode] = []
    with tempfile.TemporaryDirectory(prefix="tandem-switcher-") as tmp:
        for episode_id, key in rows:
            if not key:
                continue
            local = object_store.get_file(key, Path(tmp) / f"{episode_id}.mcap")
            episode = switcher_episode_from_recording(local, n_points)
            os.unlink(local)
            if episode is not None:
                episodes.append(episode)
    if episode_ids is not None:
        by_id = {e.episode_id: e for e in episodes}
        missing = [i for i in episode_ids if i not in by_id]
        if missing:
            raise DatasetError(f"{len(missing)} of the {len(episode_ids)} episodes asked for are "
                               f"not in this database/object store (e.g. {missing[0]})")
        episodes = [by_id[i] for i in episode_ids]
    if progress is not None:
        progress(f"[switcher] {len(episodes)} of {len(rows)} assist-manual episodes "
                 "had a manual switch")
    return episodes
