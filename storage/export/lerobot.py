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
drove: ``human``, ``policy:grasp``...), ``trigger``, ``intervention`` (a human chose the
action), ``policy_proposal`` (the policy's action, also while the human drove: DAgger's label;
NaN where there was none), ``switch_prob`` and ``latency_ms``. ``timestamp`` is simulated time
since the episode's first frame, so it follows ``fps`` exactly; ``wall_time`` is the real time.
A gap in ``timestamp`` means the recorder dropped steps (it says so in its events).
"""

from __future__ import annotations

import json
import os
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from storage.export.episode_arrays import EpisodeArrays, load_episode_arrays
from storage.export.errors import ExportError, MissingDependencyError

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILE_SIZE_IN_MB = 100
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
QUANTILES = (0.01, 0.10, 0.50, 0.90, 0.99)
POSE_NAMES = ["x", "y", "z", "qw", "qx", "qy", "qz"]
_REPO_ID = re.compile(r"^[A-Za-z0-9_.\-]+/[A-Za-z0-9_.\-]+$")


@dataclass(frozen=True)
class LeRobotExport:
    """What :func:`export_lerobot` wrote."""

    root: Path
    repo_id: str
    episodes: int
    frames: int
    fps: int
    features: dict[str, dict[str, Any]]


def _feature(dtype: str, shape: Sequence[int], names: Any = None) -> dict[str, Any]:
    return {"dtype": dtype, "shape": list(shape), "names": names}


def _features(first: EpisodeArrays, include_points: bool) -> dict[str, dict[str, Any]]:
    meta = first.meta
    dof = first.qpos.shape[1]
    joint_names = meta.joint_names if len(meta.joint_names) == dof else None
    action_dim = first.action.shape[1]
    features: dict[str, dict[str, Any]] = {
        "observation.state": _feature("float32", (dof,), joint_names),
        "observation.velocity": _feature("float32", (dof,), joint_names),
        "observation.ee_pose": _feature("float32", (7,), POSE_NAMES),
    }
    if first.object_names:
        features["observation.environment_state"] = _feature(
            "float32", (7 * len(first.object_names),),
            [f"{name}.{axis}" for name in first.object_names for axis in POSE_NAMES])
    if include_points and first.points is not None:
        features["observation.points"] = _feature("float32", first.points.shape[1:],
                                                  ["point", "xyz"])
    features.update({
        "action": _feature("float32", (action_dim,), None),
        "policy_proposal": _feature("float32", (action_dim,), None),
        "control_source": _feature("string", (1,)),
        "trigger": _feature("string", (1,)),
        "intervention": _feature("bool", (1,)),
        "switch_prob": _feature("float32", (1,)),
        "latency_ms": _feature("float32", (1,)),
        "wall_time": _feature("float64", (1,)),
        "next.done": _feature("bool", (1,)),
        "timestamp": _feature("float32", (1,)),
        "frame_index": _feature("int64", (1,)),
        "episode_index": _feature("int64", (1,)),
        "index": _feature("int64", (1,)),
        "task_index": _feature("int64", (1,)),
    })
    return features


def _columns(episode: EpisodeArrays, features: dict[str, dict[str, Any]], episode_index: int,
             first_index: int, task_index: int) -> dict[str, np.ndarray | list[str]]:
    t = episode.length
    columns: dict[str, np.ndarray | list[str]] = {
        "observation.state": episode.qpos,
        "observation.velocity": episode.qvel,
        "observation.ee_pose": episode.ee_pose,
        "action": episode.action,
        "policy_proposal": episode.policy_proposal,
        "control_source": episode.control_source,
        "trigger": episode.trigger,
        "intervention": episode.intervention,
        "switch_prob": episode.switch_prob,
        "latency_ms": episode.latency_ms,
        "wall_time": (episode.wall_time_ns - episode.wall_time_ns[0]) / 1e9,
        "next.done": np.arange(t) == t - 1,
        "timestamp": (episode.sim_time - episode.sim_time[0]).astype(np.float32),
        "frame_index": np.arange(t, dtype=np.int64),
        "episode_index": np.full(t, episode_index, dtype=np.int64),
        "index": np.arange(first_index, first_index + t, dtype=np.int64),
        "task_index": np.full(t, task_index, dtype=np.int64),
    }
    if "observation.environment_state" in features:
        columns["observation.environment_state"] = episode.object_poses.reshape(t, -1)
    if "observation.points" in features:
        if episode.points is None or list(episode.points.shape[1:]) != features[
                "observation.points"]["shape"]:
            raise ExportError(f"{episode.path}: point clouds differ from the first episode's")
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


def _check_compatible(first: EpisodeArrays, other: EpisodeArrays) -> None:
    for name, a, b in [
        ("robot", first.meta.robot, other.meta.robot),
        ("joint names", first.meta.joint_names, other.meta.joint_names),
        ("control rate", first.meta.control_hz, other.meta.control_hz),
        ("action size", first.action.shape[1], other.action.shape[1]),
        ("objects", first.object_names, other.object_names),
    ]:
        if a != b:
            raise ExportError(f"cannot mix episodes in one LeRobot dataset: {other.path} has "
                              f"{name} {b!r}, the first episode {a!r}")


def export_lerobot(
    recordings: Sequence[str | os.PathLike[str]],
    root: str | os.PathLike[str],
    *,
    repo_id: str = "tandem/episodes",
    include_points: bool = True,
    robot_type: str | None = None,
) -> LeRobotExport:
    """Write ``recordings`` (finished ``.mcap`` files) as one LeRobot v3.0 dataset at ``root``.

    ``root`` must not exist or be empty. All episodes must share robot, joints, control rate,
    action size and objects. The task text of an episode is ``meta.extra["instruction"]`` if
    given, else ``meta.task``.
    """
    if not recordings:
        raise ExportError("nothing to export: no recordings given")
    if not _REPO_ID.match(repo_id):
        raise ExportError(f"repo_id must look like 'owner/name', got {repo_id!r}")
    root = Path(root)
    if root.exists() and any(root.iterdir()):
        raise ExportError(f"{root} exists and is not empty")
    first = load_episode_arrays(recordings[0])
    fps_float = first.meta.control_hz
    fps = round(fps_float)
    if abs(fps - fps_float) > 1e-6:
        raise ExportError(f"LeRobot needs an integer fps; the control rate is {fps_float} Hz")
    features = _features(first, include_points)

    tasks: list[str] = []
    episode_rows: list[dict[str, Any]] = []
    episode_stats: list[dict[str, Any]] = []
    frame_counts: list[int] = []
    chunk_index = file_index = 0
    writer: pq.ParquetWriter | None = None
    file_bytes = 0
    total_frames = 0
    try:
        for episode_index, recording in enumerate(recordings):
            episode = first if episode_index == 0 else load_episode_arrays(recording)
            _check_compatible(first, episode)
            task = str(episode.meta.extra.get("instruction") or episode.meta.task)
            if task not in tasks:
                tasks.append(task)
            columns = _columns(episode, features, episode_index, total_frames, tasks.index(task))
            table = pa.table({key: _arrow_column(columns[key], features[key]) for key in features})
            if writer is not None and file_bytes + table.nbytes > DATA_FILE_SIZE_IN_MB * 2**20:
                writer.close()
                writer = None
                file_index += 1
                if file_index == CHUNKS_SIZE:
                    chunk_index, file_index = chunk_index + 1, 0
            if writer is None:
                path = root / DATA_PATH.format(chunk_index=chunk_index, file_index=file_index)
                path.parent.mkdir(parents=True, exist_ok=True)
                writer = pq.ParquetWriter(path, schema=table.schema, compression="snappy")
                file_bytes = 0
            writer.write_table(table)
            file_bytes += table.nbytes
            stats = {key: s for key in features
                     if (s := _stats(columns[key], features[key])) is not None}
            episode_stats.append(stats)
            frame_counts.append(episode.length)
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
                "tandem/episode_id": episode.meta.episode_id,
                "tandem/session_id": episode.meta.session_id,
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
        "fps": fps,
        "splits": {"train": f"0:{len(episode_rows)}"},
        "data_path": DATA_PATH,
        "video_path": None,
        "features": features,
    }
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=2))
    (root / "meta" / "stats.json").write_text(
        json.dumps(_merge_stats(episode_stats, frame_counts), indent=2))
    return LeRobotExport(root=root, repo_id=repo_id, episodes=len(episode_rows),
                         frames=total_frames, fps=fps, features=features)
