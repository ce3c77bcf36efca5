"""Export recordings as a LeRobotDataset v3.0 directory (what ``lerobot`` 0.4 loads).

Written directly with pyarrow (and pandas for ``meta/tasks.parquet``, whose index LeRobot reads
as the task text), so exporting does not need ``lerobot`` itself; the tests load the result
with the real ``lerobot.datasets.lerobot_dataset.LeRobotDataset``.

Layout (LeRobot v3.0)::

    meta/info.json                       features, fps, paths, totals
    meta/stats.json                      per-feature min/max/mean/std/count/q01..q99
    meta/tasks.parquet                   task text (index) -> task_index
    meta/episodes/chunk-000/file-000.parquet   one row per episode (+ its stats/*)
    data/chunk-000/file-000.parquet      one row per frame

Per frame, beside LeRobot's usual ``observation.state`` / ``action``: ``control_source`` (who
held the robot's authority: ``human``, ``policy:grasp``...), ``arm_source`` and ``hand_source``
(who produced each part's command: the copilot's hand is ``policy:hand`` under a ``human``
step; older recordings: the ``control_source``), ``trigger``, ``intervention`` (a human chose
the action, by ``control_source``), ``pre_intervention`` (the step lies in a take-over's
pre-intervention window, from the recording's ``takeover`` events:
`storage.recording.interventions`), ``policy_proposal`` (the policy's action; in `autonomy`
on every step, the human's included: DAgger's label; NaN where there was none),
``switch_prob``, ``policy_uncertainty`` (the task policy's ensemble disagreement in
`autonomy`, what its detector thresholds; NaN elsewhere) and ``latency_ms``.
``timestamp`` is simulated time since the episode's first frame, so it follows ``fps`` exactly;
``wall_time`` is the real time. A gap in ``timestamp`` means the recorder dropped steps (it
says so in its events).

Objects are stored by role, not by name, so that episodes with different target objects (every
pick_place episode draws its own) share one fixed-size feature: ``observation.environment_state``
is ``target.{x,y,z,qw,qx,qy,qz}`` followed by the same seven values of each fixture in the first
episode's order (``box.x``... for pick_place). The target is the recording's
``meta.extra["target_object"]`` (the session server writes it), else its first object (the sim
reports the target first). Which object filled the target slot is said twice: per episode in the
episode table (``tandem/target_object``) and per frame in the string feature ``target_object``,
so that a frame drawn at random from a shuffled loader still names its object. (String features
are outside ``observation.*`` on purpose: LeRobot makes every ``observation.*`` key a policy
input, and it keeps no statistics for strings.)

Episode identity: ``tandem/episode_id`` in the episode table and the per-frame string feature
``episode_id`` are the database index's episode id when the caller passes ``episode_ids`` (what
``tandem export lerobot`` does, so a frame joins back to ``GET /api/v1/episodes/{id}``), else the
recording's own id; ``tandem/recording_id`` is always the recording's id (``<session>-<index>``).

Episodes that cannot share one dataset (different robots, joints, control rates, action sizes
or fixtures) are refused with :class:`IncompatibleEpisodesError` after reading each recording's
metadata and first step, before anything is written. The dataset is written into a hidden
sibling directory and renamed to ``root`` at the end, so a failed export leaves nothing behind
and ``root`` never holds half a dataset (only a killed process can leave a
``.<name>.partial-*`` sibling); an existing non-empty ``root`` is refused, never replaced.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import uuid
import warnings
from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from storage.export.episode_arrays import EpisodeArrays, load_episode_arrays
from storage.export.errors import ExportError, MissingDependencyError
from storage.recording.reader import iter_steps, read_meta
from storage.recording.step import EpisodeMeta

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILE_SIZE_IN_MB = 100
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
POSE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz"]
#: The slot of the task's target object in ``observation.environment_state``.
TARGET_SLOT = "target"
_REPO_ID = re.compile(r"^[A-Za-z0-9_.\-]+/[A-Za-z0-9_.\-]+$")


class IncompatibleEpisodesError(ExportError):
    """The selected episodes cannot be one LeRobot dataset (two robots, two action sizes...)."""


@dataclass(frozen=True)
class LeRobotExport:
    """What :func:`export_lerobot` wrote."""

    root: Path
    repo_id: str
    episodes: int
    frames: int
    fps: int
    features: dict[str, dict[str, Any]]


@dataclass(frozen=True)
class _Header:
    """What the compatibility check needs of a recording: its metadata and first step."""

    path: Path
    meta: EpisodeMeta
    dof: int
    action_dim: int
    object_names: list[str]


def _read_header(path: Path) -> _Header:
    meta = read_meta(path)
    # Only the first step is decoded: checking a large selection must not load every episode.
    with closing(iter_steps(path)) as steps:
        first = next(steps, None)
    if first is None:
        raise ExportError(f"{path} has no steps to export")
    return _Header(path=path, meta=meta, dof=len(first.qpos), action_dim=len(first.action),
                   object_names=list(first.object_poses))


def _target_of(path: Path, meta: EpisodeMeta, object_names: Sequence[str]) -> str | None:
    """The name of the episode's target object (None: the episode reports no objects)."""
    if not object_names:
        return None
    named = meta.extra.get("target_object")
    if named is None:
        return object_names[0]  # the sim lists the target first (TandemTask.task_actors)
    if named not in object_names:
        raise ExportError(f"{path}: target object {named!r} is not among its recorded objects "
                          f"{list(object_names)!r}")
    return str(named)


def _fixtures_of(path: Path, meta: EpisodeMeta, object_names: Sequence[str]) -> list[str]:
    target = _target_of(path, meta, object_names)
    return [name for name in object_names if name != target]


@dataclass(frozen=True)
class _Plan:
    """What every episode of the dataset shares, settled before anything is written."""

    first: _Header
    fps: int
    fixtures: list[str]  # fixture slots, in the first episode's order
    has_objects: bool


def _plan(paths: Sequence[Path]) -> _Plan:
    """Check that all recordings fit one dataset; raises before any output exists."""
    headers = [_read_header(path) for path in paths]
    first = headers[0]
    fps = round(first.meta.control_hz)
    if abs(fps - first.meta.control_hz) > 1e-6:
        raise IncompatibleEpisodesError(
            f"LeRobot needs an integer fps; the control rate is {first.meta.control_hz} Hz")
    fixtures = _fixtures_of(first.path, first.meta, first.object_names)
    for other in headers[1:]:
        other_fixtures = _fixtures_of(other.path, other.meta, other.object_names)
        for name, a, b in [
            ("robot", first.meta.robot, other.meta.robot),
            ("joint names", first.meta.joint_names, other.meta.joint_names),
            ("joint count", first.dof, other.dof),
            ("control rate", first.meta.control_hz, other.meta.control_hz),
            ("action size", first.action_dim, other.action_dim),
            # The target may differ (it has its own slot); the fixtures fill fixed slots.
            ("objects", bool(first.object_names), bool(other.object_names)),
            ("fixtures", sorted(fixtures), sorted(other_fixtures)),
        ]:
            if a != b:
                raise IncompatibleEpisodesError(
                    f"cannot mix episodes in one LeRobot dataset: {other.path} has {name} {b!r}, "
                    f"the first episode ({first.path}) {a!r}")
    return _Plan(first=first, fps=fps, fixtures=fixtures, has_objects=bool(first.object_names))


def _feature(dtype: str, shape: Sequence[int], names: Any = None) -> dict[str, Any]:
    return {"dtype": dtype, "shape": list(shape), "names": names}


def _features(plan: _Plan, first: EpisodeArrays, include_points: bool
              ) -> dict[str, dict[str, Any]]:
    meta = first.meta
    dof = first.qpos.shape[1]
    joint_names = meta.joint_names if len(meta.joint_names) == dof else None
    action_dim = first.action.shape[1]
    features: dict[str, dict[str, Any]] = {
        "observation.state": _feature("float32", (dof,), joint_names),
        "observation.velocity": _feature("float32", (dof,), joint_names),
        "observation.ee_pose": _feature("float32", (7,), POSE_NAMES),
    }
    if plan.has_objects:
        slots = [TARGET_SLOT, *plan.fixtures]
        features["observation.environment_state"] = _feature(
            "float32", (7 * len(slots),),
            [f"{slot}.{axis}" for slot in slots for axis in POSE_NAMES])
    if include_points and first.points is not None:
        features["observation.points"] = _feature("float32", first.points.shape[1:],
                                                  ["point", "xyz"])
    features.update({
        "action": _feature("float32", (action_dim,), None),
        "policy_proposal": _feature("float32", (action_dim,), None),
        "control_source": _feature("string", (1,)),
        "arm_source": _feature("string", (1,)),
        "hand_source": _feature("string", (1,)),
        "trigger": _feature("string", (1,)),
        "intervention": _feature("bool", (1,)),
        "pre_intervention": _feature("bool", (1,)),
        "switch_prob": _feature("float32", (1,)),
        "policy_uncertainty": _feature("float32", (1,)),
        "latency_ms": _feature("float32", (1,)),
        "wall_time": _feature("float64", (1,)),
        "episode_id": _feature("string", (1,)),
    })
    if plan.has_objects:
        features["target_object"] = _feature("string", (1,))
    features.update({
        "next.done": _feature("bool", (1,)),
        "timestamp": _feature("float32", (1,)),
        "frame_index": _feature("int64", (1,)),
        "episode_index": _feature("int64", (1,)),
        "index": _feature("int64", (1,)),
        "task_index": _feature("int64", (1,)),
    })
    return features


def _environment_state(episode: EpisodeArrays, target: str, fixtures: Sequence[str]
                       ) -> np.ndarray:
    """(T, 7 * slots) poses in slot order: the target, then the fixtures."""
    names = episode.object_names
    if sorted(names) != sorted([target, *fixtures]):
        # _plan checked the first step; the full read says the set held, so this is a bug guard.
        raise ExportError(f"{episode.path}: objects {names!r} do not fill the slots "
                          f"{[target, *fixtures]!r}")
    order = [names.index(target), *(names.index(name) for name in fixtures)]
    return episode.object_poses[:, order, :].reshape(episode.length, -1)


def _columns(episode: EpisodeArrays, plan: _Plan, features: dict[str, dict[str, Any]],
             episode_index: int, first_index: int, task_index: int, episode_id: str
             ) -> dict[str, np.ndarray | list[str]]:
    t = episode.length
    columns: dict[str, np.ndarray | list[str]] = {
        "observation.state": episode.qpos,
        "observation.velocity": episode.qvel,
        "observation.ee_pose": episode.ee_pose,
        "action": episode.action,
        "policy_proposal": episode.policy_proposal,
        "control_source": episode.control_source,
        "arm_source": episode.arm_source,
        "hand_source": episode.hand_source,
        "trigger": episode.trigger,
        "intervention": episode.intervention,
        "pre_intervention": episode.pre_intervention,
        "switch_prob": episode.switch_prob,
        "policy_uncertainty": episode.policy_uncertainty,
        "latency_ms": episode.latency_ms,
        "wall_time": (episode.wall_time_ns - episode.wall_time_ns[0]) / 1e9,
        "episode_id": [episode_id] * t,
        "next.done": np.arange(t) == t - 1,
        "timestamp": (episode.sim_time - episode.sim_time[0]).astype(np.float32),
        "frame_index": np.arange(t, dtype=np.int64),
        "episode_index": np.full(t, episode_index, dtype=np.int64),
        "index": np.arange(first_index, first_index + t, dtype=np.int64),
        "task_index": np.full(t, task_index, dtype=np.int64),
    }
    if plan.has_objects:
        target = _target_of(episode.path, episode.meta, episode.object_names)
        assert target is not None  # has_objects and _plan's check: every episode has objects
        columns["observation.environment_state"] = _environment_state(
            episode, target, plan.fixtures)
        columns["target_object"] = [target] * t
    if "observation.points" in features:
        if episode.points is None or list(episode.points.shape[1:]) != features[
                "observation.points"]["shape"]:
            raise ExportError(f"{episode.path}: point clouds differ from the first episode's "
                              "(pass include_points=False / --no-points to leave them out)")
        columns["observation.points"] = episode.points
    return columns


def _arrow_column(values: np.ndarray | list[str], feature: dict[str, Any]) -> pa.Array:
    dtype, shape = feature["dtype"], feature["shape"]
    if dtype == "string":
        return pa.array(values, type=pa.string())
    array = np.asarray(values)
    if shape == [1]:
        return pa.array(array.astype(dtype))
    # Fixed-size lists are how `datasets` stores Sequence(length=n) and Array2D features.
    flat = pa.array(array.astype(dtype).reshape(-1))
    for size in reversed(shape):
        flat = pa.FixedSizeListArray.from_arrays(flat, size)
    return flat


def _stats(values: np.ndarray | list[str], feature: dict[str, Any]) -> dict[str, list[Any]] | None:
    if feature["dtype"] == "string":
        return None  # LeRobot keeps no statistics for strings either
    array = np.asarray(values, dtype=np.float64)
    if feature["shape"] == [1]:
        array = array.reshape(-1, 1)
    elif len(feature["shape"]) == 2:
        array = array.reshape(-1, feature["shape"][-1])  # per coordinate over all points
    finite = np.where(np.isfinite(array), array, np.nan)
    with np.errstate(all="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns are expected
        stats: dict[str, Any] = {
            "min": np.nanmin(finite, axis=0), "max": np.nanmax(finite, axis=0),
            "mean": np.nanmean(finite, axis=0), "std": np.nanstd(finite, axis=0),
            "count": np.array([len(array)]),
        }
        for q in QUANTILES:
            stats[f"q{int(q * 100):02d}"] = np.nanquantile(finite, q, axis=0)
    # All-NaN columns (no proposals at all) get zeros rather than NaN in stats.json.
    return {key: np.nan_to_num(value, nan=0.0).tolist() for key, value in stats.items()}


def _merge_stats(per_episode: list[dict[str, Any]], counts: list[int]) -> dict[str, Any]:
    """Dataset stats from episode stats: exact min/max/mean/std, count-weighted quantiles."""
    weights = np.asarray(counts, dtype=np.float64)
    merged: dict[str, Any] = {}
    for key in per_episode[0]:
        values = {name: np.array([ep[key][name] for ep in per_episode])
                  for name in per_episode[0][key]}
        mean = np.average(values["mean"], axis=0, weights=weights)
        variance = np.average(values["std"] ** 2 + (values["mean"] - mean) ** 2, axis=0,
                              weights=weights)
        merged[key] = {
            "min": values["min"].min(axis=0).tolist(), "max": values["max"].max(axis=0).tolist(),
            "mean": mean.tolist(), "std": np.sqrt(variance).tolist(),
            "count": [int(weights.sum())],
        }
        for q in QUANTILES:
            name = f"q{int(q * 100):02d}"
            merged[key][name] = np.average(values[name], axis=0, weights=weights).tolist()
    return merged


def _write_tasks(root: Path, tasks: list[str]) -> None:
    try:
        import pandas as pd
    except ImportError as exc:  # pragma: no cover - depends on the installed extras
        raise MissingDependencyError(
            "the LeRobot export needs pandas (pip install 'tandem[lerobot]')") from exc
    path = root / "meta" / "tasks.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    frame = pd.DataFrame({"task_index": np.arange(len(tasks), dtype=np.int64)}, index=tasks)
    frame.to_parquet(path)


def _check_target(root: Path) -> None:
    if root.is_dir():
        if any(root.iterdir()):
            raise ExportError(f"{root} exists and is not empty")
    elif root.exists():
        raise ExportError(f"{root} exists and is not a directory")


def _missing_ancestors(path: Path) -> list[Path]:
    """The ancestors of ``path`` that do not exist yet, deepest first."""
    missing = []
    for parent in path.absolute().parents:
        if parent.exists():
            break
        missing.append(parent)
    return missing


def _move_into_place(staging: Path, root: Path) -> None:
    try:
        # rename(2) replaces an empty directory and refuses a non-empty one (or a file), so a
        # target that filled up since _check_target is never clobbered.
        os.rename(staging, root)
    except OSError as exc:
        if exc.errno in (errno.ENOTEMPTY, errno.EEXIST, errno.ENOTDIR, errno.EISDIR):
            raise ExportError(f"{root} appeared or filled up during the export; "
                              "left it as it was") from exc
        raise


def export_lerobot(
    recordings: Sequence[str | os.PathLike[str]],
    root: str | os.PathLike[str],
    *,
    repo_id: str = "tandem/episodes",
    include_points: bool = True,
    robot_type: str | None = None,
    episode_ids: Sequence[str] | None = None,
) -> LeRobotExport:
    """Write ``recordings`` (finished ``.mcap`` files) as one LeRobot v3.0 dataset at ``root``.

    ``root`` must not exist or be empty; it appears complete or not at all. All episodes must
    share robot, joints, control rate, action size and fixtures (the target object may differ;
    see the module docstring); otherwise :class:`IncompatibleEpisodesError` is raised before
    anything is written. ``episode_ids`` (one per recording) are the database index's ids, stored
    as ``tandem/episode_id``; without them the recordings' own ids are. The task text of an
    episode is ``meta.extra["instruction"]`` if given, else ``meta.task``.
    """
    if not recordings:
        raise ExportError("nothing to export: no recordings given")
    if not _REPO_ID.match(repo_id):
        raise ExportError(f"repo_id must look like 'owner/name', got {repo_id!r}")
    if episode_ids is not None and len(episode_ids) != len(recordings):
        raise ExportError(f"{len(episode_ids)} episode ids for {len(recordings)} recordings")
    root = Path(root)
    paths = [Path(recording) for recording in recordings]
    _check_target(root)
    plan = _plan(paths)

    created = _missing_ancestors(root)
    root.parent.mkdir(parents=True, exist_ok=True)
    # A sibling, so that the final rename stays on one file system (and so is atomic).
    staging = root.parent / f".{root.name}.partial-{uuid.uuid4().hex[:12]}"
    staging.mkdir()
    try:
        result = _write(staging, paths, plan, repo_id=repo_id, include_points=include_points,
                        robot_type=robot_type, episode_ids=episode_ids)
        _move_into_place(staging, root)
    except BaseException:
        # BaseException: an interrupted export (Ctrl-C) must not leave a partial dataset either.
        shutil.rmtree(staging, ignore_errors=True)
        for directory in created:
            try:
                directory.rmdir()
            except OSError:
                break  # someone else put something there meanwhile: theirs now
        raise
    return LeRobotExport(root=root, repo_id=repo_id, episodes=result.episodes,
                         frames=result.frames, fps=result.fps, features=result.features)


def _write(root: Path, paths: Sequence[Path], plan: _Plan, *, repo_id: str,
           include_points: bool, robot_type: str | None, episode_ids: Sequence[str] | None
           ) -> LeRobotExport:
    first = load_episode_arrays(paths[0])
    features = _features(plan, first, include_points)

    tasks: list[str] = []
    episode_rows: list[dict[str, Any]] = []
    episode_stats: list[dict[str, Any]] = []
    frame_counts: list[int] = []
    chunk_index = file_index = 0
    writer: pq.ParquetWriter | None = None
    file_bytes = 0
    total_frames = 0
    try:
        for episode_index, path in enumerate(paths):
            episode = first if episode_index == 0 else load_episode_arrays(path)
            recording_id = episode.meta.episode_id
            episode_id = recording_id if episode_ids is None else str(episode_ids[episode_index])
            task = str(episode.meta.extra.get("instruction") or episode.meta.task)
            if task not in tasks:
                tasks.append(task)
            columns = _columns(episode, plan, features, episode_index, total_frames,
                               tasks.index(task), episode_id)
            table = pa.table({key: _arrow_column(columns[key], features[key]) for key in features})
            if writer is not None and file_bytes + table.nbytes > DATA_FILE_SIZE_IN_MB * 2**20:
                writer.close()
                writer = None
                file_index += 1
                if file_index == CHUNKS_SIZE:
                    chunk_index, file_index = chunk_index + 1, 0
            if writer is None:
                data_path = root / DATA_PATH.format(chunk_index=chunk_index, file_index=file_index)
                data_path.parent.mkdir(parents=True, exist_ok=True)
                writer = pq.ParquetWriter(data_path, schema=table.schema, compression="snappy")
                file_bytes = 0
            writer.write_table(table)
            file_bytes += table.nbytes
            stats = {key: s for key in features
                     if (s := _stats(columns[key], features[key])) is not None}
            episode_stats.append(stats)
            frame_counts.append(episode.length)
            target = _target_of(episode.path, episode.meta, episode.object_names)
            row: dict[str, Any] = {
                "episode_index": episode_index,
                "tasks": [task],
                "length": episode.length,
                "data/chunk_index": chunk_index,
                "data/file_index": file_index,
                "dataset_from_index": total_frames,
                "dataset_to_index": total_frames + episode.length,
                "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0,
                "tandem/episode_id": episode_id,
                "tandem/recording_id": recording_id,
                "tandem/session_id": episode.meta.session_id,
                "tandem/target_object": target or "",
                "tandem/outcome": episode.outcome or "",
                "tandem/seed": -1 if episode.meta.seed is None else int(episode.meta.seed),
                "tandem/intervention_frames": int(episode.intervention.sum()),
            }
            for key, feature_stats in stats.items():
                for name, value in feature_stats.items():
                    row[f"stats/{key}/{name}"] = value
            episode_rows.append(row)
            total_frames += episode.length
    finally:
        if writer is not None:
            writer.close()

    episodes_path = root / EPISODES_PATH.format(chunk_index=0, file_index=0)
    episodes_path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(episode_rows), episodes_path)
    _write_tasks(root, tasks)
    info = {
        "codebase_version": CODEBASE_VERSION,
        "robot_type": robot_type or first.meta.robot,
        "total_episodes": len(episode_rows),
        "total_frames": total_frames,
        "total_tasks": len(tasks),
        "chunks_size": CHUNKS_SIZE,
        "data_files_size_in_mb": DATA_FILE_SIZE_IN_MB,
        "video_files_size_in_mb": 200,
        "fps": plan.fps,
        "splits": {"train": f"0:{len(episode_rows)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    (root / "meta" / "stats.json").write_text(
        json.dumps(_merge_stats(episode_stats, frame_counts), indent=2))
    return LeRobotExport(root=root, repo_id=repo_id, episodes=len(episode_rows),
                         frames=total_frames, fps=plan.fps, features=features)
