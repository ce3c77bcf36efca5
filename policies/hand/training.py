"""Behaviour cloning of the hand policy: a `HandGRU` trained to reproduce the hybrid dataset's
commanded targets, sequence by sequence from the grasp trigger on.

The loss is the mean squared error of ``targets - q`` over every step of every sequence, in
output-standard units (padding masked out). Sequences are held out by episode (a hash of the id,
per source), and the held-out error (RMS, rad, per source) is the learned component's metric.
`zero_forces` trains with the fingertip-force inputs zeroed: the "no touch" ablation.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from policies.errors import DatasetError
from policies.hand.dataset import SOURCES, HandDataset, HandSequence
from policies.hand.features import force_columns
from policies.hand.model import HandGRU
from policies.runtime import limit_torch_threads
from policies.training import Progress, seeded_generator, train_epochs


@dataclass(frozen=True)
class HandTrainConfig:
    """Optimisation settings (the shipped checkpoint's: see docs/benchmarks.md)."""

    epochs: int = 60
    batch_size: int = 8  # sequences
    learning_rate: float = 3e-3
    weight_decay: float = 1e-4
    hidden: int = 64
    seed: int = 0
    threads: int = 1
    zero_forces: bool = False


@dataclass(frozen=True)
class HandTrainReport:
    """Sizes, losses, the held-out metric and wall-clock time of one training run."""

    n_train: int
    n_held_out: int
    train_steps: int
    epoch_losses: list[float] = field(default_factory=list)
    held_out_rms: dict[str, float] = field(default_factory=dict)  # rad, per source and "all"
    seconds: float = 0.0
    config: dict = field(default_factory=dict)


def _padded(sequences: Sequence[HandSequence], zero_forces: slice | None
            ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(B, T, D) features, (B, T, H) deltas and (B, T) mask, padded to the longest."""
    length = max(s.n_steps for s in sequences)
    d, h = sequences[0].features.shape[1], sequences[0].deltas.shape[1]
    x = np.zeros((len(sequences), length, d), dtype=np.float32)
    y = np.zeros((len(sequences), length, h), dtype=np.float32)
    mask = np.zeros((len(sequences), length), dtype=np.float32)
    for i, s in enumerate(sequences):
        x[i, : s.n_steps] = s.features
        y[i, : s.n_steps] = s.deltas
        mask[i, : s.n_steps] = 1.0
    if zero_forces is not None:
        x[:, :, zero_forces] = 0.0
    return torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(mask)


def held_out_rms(model: HandGRU, sequences: Sequence[HandSequence],
                 zero_forces: slice | None = None) -> dict[str, float]:
    """RMS error of the predicted ``targets - q`` (rad), per source and over all steps."""
    out: dict[str, float] = {}
    groups = {source: [s for s in sequences if s.source == source] for source in SOURCES}
    groups["all"] = list(sequences)
    with torch.inference_mode():
        for name, group in groups.items():
            if not group:
                continue
            x, y, mask = _padded(group, zero_forces)
            prediction, _ = model(x)
            squared = ((prediction - y) ** 2).mean(dim=-1)
            out[name] = float(torch.sqrt((squared * mask).sum() / mask.sum()))
    return out


def train_hand_policy(dataset: HandDataset, config: HandTrainConfig = HandTrainConfig(),
                      robot: str = "xarm7_ability", progress: Progress | None = None
                      ) -> tuple[HandGRU, HandTrainReport]:
    """Train a `HandGRU` on `dataset`'s train split; report on its held-out split."""
    limit_torch_threads(config.threads)
    rng = seeded_generator(config.seed)
    started = time.perf_counter()
    if len(dataset.sequences) < 2:
        raise DatasetError(f"need at least 2 hand sequences, got {len(dataset.sequences)}")
    train, held_out = dataset.split()
    first = train[0]
    model = HandGRU(first.features.shape[1], first.deltas.shape[1], config.hidden, robot=robot)
    from sim.robots.fingertips import fingertips
    from sim.robots.specs import get_robot_spec

    spec = get_robot_spec(robot)
    n_fingers = len(fingertips(robot).fingers)
    n_joints = len(spec.hand_joint_names)
    forces = force_columns(n_joints, first.features.shape[1] - n_joints - n_fingers, n_fingers)
    zero = forces if config.zero_forces else None
    features = np.concatenate([s.features for s in train])
    if zero is not None:
        features[:, zero] = 0.0
    model.fit_normalization(features, np.concatenate([s.deltas for s in train]))

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        x, y, mask = _padded([train[i] for i in idx], zero)
        prediction, _ = model(x)
        error = model.normalized_error(prediction, y).mean(dim=-1)
        return {"mse": (error * mask).sum() / mask.sum()}

    history = train_epochs(model, len(train), batch_losses, config, rng, progress, "hand",
                           progress_lines=10)
    report = HandTrainReport(
        n_train=len(train), n_held_out=len(held_out),
        train_steps=int(sum(s.n_steps for s in train)),
        epoch_losses=history.get("mse", []),
        held_out_rms=held_out_rms(model, held_out, zero) if held_out else {},
        seconds=time.perf_counter() - started, config=asdict(config))
    return model, report
