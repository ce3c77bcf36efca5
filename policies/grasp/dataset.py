"""Grasp training data: object clouds and the grasps lift-tested on them in simulation.

Stored as one ``.npz`` (arrays) with a JSON metadata string, written atomically. Each row is one
lift test: the cloud the camera saw before the grasp (robot base frame), the palm pose and the
finger targets tried, the object it was, and whether it lifted (`lifted`). The CVAE learns from
the rows that lifted (`successes()`); the grasp scorer from all of them. Files written before
`lifted` existed held successes only and load as all-lifted.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from policies.errors import DatasetError
from policies.grasp.hand_pose import encode_hand_poses


@dataclass(frozen=True)
class GraspDataset:
    """Successful grasps: `points` (M, N, 3), `wrists` (M, 4, 4), `fingers` (M, F)."""

    points: np.ndarray
    wrists: np.ndarray
    fingers: np.ndarray
    object_ids: np.ndarray  # (M,) str
    metadata: dict[str, Any] = field(default_factory=dict)
    lifted: np.ndarray | None = None  # (M,) bool; None: every row lifted

    def __post_init__(self) -> None:
        m = self.points.shape[0]
        if self.lifted is None:
            object.__setattr__(self, "lifted", np.ones(m, dtype=bool))
        object.__setattr__(self, "lifted", np.asarray(self.lifted, dtype=bool))
        if self.lifted.shape != (m,):  # type: ignore[union-attr]
            raise DatasetError("grasp dataset `lifted` must have one flag per grasp")
        if self.points.ndim != 3 or self.points.shape[2] != 3:
            raise DatasetError(f"grasp points must be (M, N, 3), got {self.points.shape}")
        if (self.wrists.shape != (m, 4, 4) or self.fingers.shape[0] != m
                or self.object_ids.shape != (m,)):
            raise DatasetError("grasp dataset arrays disagree on the number of grasps")

    def __len__(self) -> int:
        return int(self.points.shape[0])

    def centroids(self) -> np.ndarray:
        """(M, 3) cloud centroids (what poses are expressed relative to)."""
        return self.points.mean(axis=1)

    def centred_points(self) -> np.ndarray:
        """(M, N, 3) clouds minus their centroids."""
        return (self.points - self.centroids()[:, None, :]).astype(np.float32)

    def pose_vectors(self) -> np.ndarray:
        """(M, 9 + F) CVAE targets."""
        return encode_hand_poses(self.wrists, self.fingers, self.centroids()).astype(np.float32)

    def subset(self, mask: np.ndarray) -> GraspDataset:
        """The rows where `mask` is true."""
        return GraspDataset(
            self.points[mask], self.wrists[mask], self.fingers[mask], self.object_ids[mask],
            dict(self.metadata), self.lifted[mask],  # type: ignore[index]
        )

    def successes(self) -> GraspDataset:
        """The rows whose grasp lifted the object (what the CVAE learns)."""
        return self.subset(self.lifted)  # type: ignore[arg-type]

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write to `path` (``.npz``) atomically."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(
            tmp,
            points=self.points.astype(np.float32),
            wrists=self.wrists.astype(np.float64),
            fingers=self.fingers.astype(np.float32),
            object_ids=self.object_ids.astype(str),
            lifted=np.asarray(self.lifted, dtype=bool),
            metadata=np.array(json.dumps(self.metadata)),
        )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> GraspDataset:
        """Read a dataset written by `save`; `DatasetError` if missing or malformed."""
        path = Path(path)
        if not path.is_file():
            raise DatasetError(
                f"no grasp dataset at {path}; generate one with `tandem train grasp --synthesize`"
            )
        try:
            with np.load(path, allow_pickle=False) as data:
                return cls(
                    data["points"], data["wrists"], data["fingers"], data["object_ids"],
                    json.loads(str(data["metadata"])),
                    data["lifted"] if "lifted" in data.files else None,
                )
        except (OSError, KeyError, ValueError) as exc:
            raise DatasetError(f"{path} is not a readable grasp dataset: {exc}") from exc


def concatenate(datasets: list[GraspDataset]) -> GraspDataset:
    """One dataset holding the rows of all `datasets` (metadata of the first)."""
    if not datasets:
        raise DatasetError("nothing to concatenate")
    return GraspDataset(
        np.concatenate([d.points for d in datasets]),
        np.concatenate([d.wrists for d in datasets]),
        np.concatenate([d.fingers for d in datasets]),
        np.concatenate([d.object_ids for d in datasets]),
        dict(datasets[0].metadata),
        np.concatenate([d.lifted for d in datasets]),
    )
