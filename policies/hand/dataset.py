"""Hand-policy training data: sequences of what the hand sensed and what it was commanded.

A sequence runs from a grasp's trigger to its end (release, or the end of the episode): per step
the feature vector (`policies.hand.features`) and the label, the commanded targets minus the
measured angles. Sequences come from two sources, the hybrid dataset of DexGrasp Copilot:

- ``force-controller``: the parametric controller grasping in simulation
  (`policies.hand.sim_episodes`);
- ``operator``: operators' own hands in episodes recorded through the server, read back from
  storage (`policies.hand.recorded`).
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from policies.errors import DatasetError

SOURCES = ("force-controller", "operator")
HELD_OUT_FRACTION = 0.2


@dataclass(frozen=True)
class HandSequence:
    """One grasp, step by step (arrays indexed by step)."""

    episode_id: str
    source: str  # one of SOURCES
    object_id: str
    features: np.ndarray  # (T, D) float32
    deltas: np.ndarray  # (T, H) commanded targets - measured angles, rad

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise DatasetError(f"{self.episode_id}: unknown source {self.source!r}")
        if (self.features.ndim != 2 or self.deltas.ndim != 2
                or len(self.features) != len(self.deltas) or len(self.features) < 1):
            raise DatasetError(f"{self.episode_id}: features {self.features.shape} and deltas "
                               f"{self.deltas.shape} must be (T, D) and (T, H), T >= 1")
        if not (np.all(np.isfinite(self.features)) and np.all(np.isfinite(self.deltas))):
            raise DatasetError(f"{self.episode_id}: non-finite values")

    @property
    def n_steps(self) -> int:
        """Number of steps."""
        return int(len(self.features))


@dataclass
class HandDataset:
    """Sequences plus where they came from."""

    sequences: list[HandSequence]
    metadata: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, dict[str, int]]:
        """Per source: sequences and steps."""
        out: dict[str, dict[str, int]] = {}
        for s in self.sequences:
            row = out.setdefault(s.source, {"sequences": 0, "steps": 0})
            row["sequences"] += 1
            row["steps"] += s.n_steps
        return out

    def split(self, held_out_fraction: float = HELD_OUT_FRACTION
              ) -> tuple[list[HandSequence], list[HandSequence]]:
        """(train, held_out) by a hash of the episode id, per source, so both sources are in
        both parts; a source with one sequence goes to train only."""
        if not 0.0 < held_out_fraction < 1.0:
            raise DatasetError(f"held-out fraction must be in (0, 1), got {held_out_fraction}")
        train: list[HandSequence] = []
        held: list[HandSequence] = []
        for source in SOURCES:
            group = sorted((s for s in self.sequences if s.source == source),
                           key=lambda s: _split_key(s.episode_id))
            n = min(round(held_out_fraction * len(group)), len(group) - 1) if group else 0
            held += group[:max(n, 0)]
            train += group[max(n, 0):]
        return train, held

    def save(self, path: str | os.PathLike[str]) -> None:
        """One ``.npz``: steps concatenated, per-sequence offsets, metadata as JSON."""
        import json

        if not self.sequences:
            raise DatasetError("no hand sequences to save")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
        np.savez_compressed(
            tmp,
            features=np.concatenate([s.features for s in self.sequences]).astype(np.float32),
            deltas=np.concatenate([s.deltas for s in self.sequences]),
            lengths=np.array([s.n_steps for s in self.sequences]),
            episode_ids=np.array([s.episode_id for s in self.sequences]),
            sources=np.array([s.source for s in self.sequences]),
            object_ids=np.array([s.object_id for s in self.sequences]),
            metadata=np.array(json.dumps(self.metadata, default=str)),
        )
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> HandDataset:
        """A dataset written by `save`; `DatasetError` if missing or malformed."""
        import json

        path = Path(path)
        if not path.is_file():
            raise DatasetError(f"no hand dataset at {path}")
        try:
            with np.load(path, allow_pickle=False) as npz:
                data = {key: npz[key] for key in npz.files}
            ends = np.cumsum(data["lengths"])
            starts = ends - data["lengths"]
            sequences = [
                HandSequence(str(data["episode_ids"][i]), str(data["sources"][i]),
                             str(data["object_ids"][i]), data["features"][a:b],
                             data["deltas"][a:b])
                for i, (a, b) in enumerate(zip(starts, ends, strict=True))
            ]
            return cls(sequences, json.loads(str(data["metadata"])))
        except (OSError, KeyError, ValueError) as exc:
            raise DatasetError(f"{path} is not a readable hand dataset: {exc}") from exc


def merge(datasets: Sequence[HandDataset]) -> HandDataset:
    """One dataset of every sequence of `datasets`, their metadata under ``parts``."""
    return HandDataset([s for d in datasets for s in d.sequences],
                       {"parts": [d.metadata for d in datasets]})


def _split_key(episode_id: str) -> float:
    return int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:8], "big") / 2.0**64
