"""Switcher training data: episodes with a labelled switch frame, and their train/held-out split.

An episode is what the switcher saw at every frame of one approach (object cloud in the robot
base frame, joint positions, end-effector pose) plus the frame where control was handed to the
grasp policy. Episodes come from storage (`policies.switcher.recorded`) or, for development and
tests, from simulated operators (`policies.switcher.sim_episodes`).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from policies.errors import DatasetError
from policies.switcher.features import DEFAULT_CAMERA_POSE, SwitcherFeatures, build_features
from policies.switcher.labels import soft_switch_labels

HELD_OUT_FRACTION = 0.2


@dataclass(frozen=True)
class SwitcherEpisode:
    """One approach, frame by frame. Arrays are indexed by frame (T first)."""

    episode_id: str
    points: np.ndarray  # (T, N, 3) object cloud in the robot base frame
    joint_q: np.ndarray  # (T, J) arm + hand joint positions
    ee_pose: np.ndarray  # (T, 7) [xyz, wxyz] in the robot base frame
    switch_frame: int  # frame at which control went to the grasp policy
    control_dt: float  # seconds per frame
    object_id: str = ""
    source: str = ""  # "recording:<path>" or "sim-generator"
    # 4x4 depth-camera pose in the robot base frame during the episode: what the camera-frame
    # ablation sees the cloud from (it changes between episodes when the camera is re-mounted).
    camera_pose: np.ndarray = field(default_factory=DEFAULT_CAMERA_POSE.copy)

    def __post_init__(self) -> None:
        t = self.points.shape[0]
        if self.points.ndim != 3 or self.points.shape[2] != 3:
            raise DatasetError(
                f"{self.episode_id}: points must be (T, N, 3), got {self.points.shape}")
        if self.joint_q.shape[0] != t or self.ee_pose.shape != (t, 7):
            raise DatasetError(f"{self.episode_id}: points, joint_q and ee_pose disagree on T")
        if not 0 <= self.switch_frame < t:
            raise DatasetError(
                f"{self.episode_id}: switch frame {self.switch_frame} not in [0, {t})")
        if self.control_dt <= 0:
            raise DatasetError(f"{self.episode_id}: control_dt must be positive")
        if self.camera_pose.shape != (4, 4):
            raise DatasetError(
                f"{self.episode_id}: camera_pose must be 4x4, got {self.camera_pose.shape}")

    @property
    def n_frames(self) -> int:
        """Number of frames."""
        return int(self.points.shape[0])

    def labels(self) -> np.ndarray:
        """(T,) soft labels around the switch frame."""
        return soft_switch_labels(self.n_frames, self.switch_frame)

    def features(self, variant: str) -> SwitcherFeatures:
        """Network inputs of every frame for `variant`."""
        return build_features(variant, self.points, self.joint_q, self.ee_pose, self.camera_pose)


def _split_key(episode_id: str) -> float:
    return int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:8], "big") / 2.0**64


def split_episodes(
    episodes: Sequence[SwitcherEpisode], held_out_fraction: float = HELD_OUT_FRACTION
) -> tuple[list[SwitcherEpisode], list[SwitcherEpisode]]:
    """(train, held_out): the `held_out_fraction` of episodes with the lowest hash of their id.
    Deterministic and independent of the order episodes come in."""
    if not 0.0 < held_out_fraction < 1.0:
        raise DatasetError(f"held-out fraction must be in (0, 1), got {held_out_fraction}")
    if len(episodes) < 2:
        raise DatasetError(f"need at least 2 episodes to split, got {len(episodes)}")
    ordered = sorted(episodes, key=lambda e: _split_key(e.episode_id))
    n_held_out = min(max(round(held_out_fraction * len(ordered)), 1), len(ordered) - 1)
    return ordered[n_held_out:], ordered[:n_held_out]


@dataclass(frozen=True)
class FrameSet:
    """All frames of several episodes stacked for training: features and soft labels."""

    points: np.ndarray | None  # (F, N, 3)
    vectors: np.ndarray  # (F, D)
    labels: np.ndarray  # (F,)


def stack_frames(
    episodes: Sequence[SwitcherEpisode], variant: str, n_points: int | None = None
) -> FrameSet:
    """Every frame of `episodes` as one training set for `variant`; clouds cut to their first
    `n_points` points (the stored clouds are random resamples, so that is a random subset)."""
    if not episodes:
        raise DatasetError("no switcher episodes to train on")
    feats = [e.features(variant) for e in episodes]
    points = None if feats[0].points is None else np.concatenate([f.points for f in feats])
    if points is not None and n_points is not None:
        if points.shape[1] < n_points:
            raise DatasetError(f"episodes have {points.shape[1]}-point clouds, {n_points} wanted")
        points = np.ascontiguousarray(points[:, :n_points])
    vectors = np.concatenate([f.vector for f in feats])
    labels = np.concatenate([e.labels() for e in episodes])
    return FrameSet(points, vectors, labels)


def save_episodes(path: str | os.PathLike[str], episodes: Sequence[SwitcherEpisode]) -> None:
    """Write episodes to one ``.npz`` (frames concatenated, with per-episode offsets)."""
    if not episodes:
        raise DatasetError("no switcher episodes to save")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lengths = np.array([e.n_frames for e in episodes])
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(
        tmp,
        points=np.concatenate([e.points for e in episodes]).astype(np.float32),
        joint_q=np.concatenate([e.joint_q for e in episodes]),
        ee_pose=np.concatenate([e.ee_pose for e in episodes]),
        lengths=lengths,
        switch_frames=np.array([e.switch_frame for e in episodes]),
        control_dt=np.array([e.control_dt for e in episodes]),
        episode_ids=np.array([e.episode_id for e in episodes]),
        object_ids=np.array([e.object_id for e in episodes]),
        sources=np.array([e.source for e in episodes]),
    )
    os.replace(tmp, path)


def load_episodes(path: str | os.PathLike[str]) -> list[SwitcherEpisode]:
    """Episodes written by `save_episodes`; `DatasetError` if missing or malformed."""
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f"no switcher episodes at {path}")
    try:
        with np.load(path, allow_pickle=False) as npz:
            data = {key: npz[key] for key in npz.files}  # each npz[key] decompresses anew
        ends = np.cumsum(data["lengths"])
        starts = ends - data["lengths"]
        return [
            SwitcherEpisode(
                episode_id=str(data["episode_ids"][i]),
                points=data["points"][a:b],
                joint_q=data["joint_q"][a:b],
                ee_pose=data["ee_pose"][a:b],
                switch_frame=int(data["switch_frames"][i]),
                control_dt=float(data["control_dt"][i]),
                object_id=str(data["object_ids"][i]),
                source=str(data["sources"][i]),
            )
            for i, (a, b) in enumerate(zip(starts, ends, strict=True))
        ]
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{path} is not a readable switcher episode file: {exc}") from exc
