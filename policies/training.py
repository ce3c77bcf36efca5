"""The training loop the policy networks share (switcher, grasp CVAE, grasp scorer).

Each epoch visits every sample once in a fresh random order, in mini-batches; AdamW steps on
the batch's objective and the learning rate follows a cosine schedule to zero over the run.
What differs between the models (augmentation, the loss) lives in the `BatchLosses` callback
each trainer hands in, which draws its random numbers from the same generator as the shuffling,
so one seed reproduces a run.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np
import torch
from torch import nn

from policies.errors import DatasetError, PolicyConfigError

Progress = Callable[[str], None]
# Sample indices of one batch -> its loss terms; the first entry is the one minimised, the
# others are reported beside it (e.g. a CVAE's reconstruction and KL).
BatchLosses = Callable[[np.ndarray], dict[str, torch.Tensor]]
# Epoch number -> this process's batches of sample indices for that epoch: weighted sampling
# (`policies.task.weighting`) and data-parallel shards (`policies.distributed`).
EpochSampler = Callable[[int], Sequence[np.ndarray]]


class LoopSettings(Protocol):
    """The optimisation settings every trainer's config carries."""

    @property
    def epochs(self) -> int: ...

    @property
    def batch_size(self) -> int: ...

    @property
    def learning_rate(self) -> float: ...

    @property
    def weight_decay(self) -> float: ...


def seeded_generator(seed: int) -> np.random.Generator:
    """Seed torch (weight initialisation, noise drawn with torch) and return the numpy generator
    for everything else; call it before building the model so its weights are seeded too."""
    torch.manual_seed(seed)
    return np.random.default_rng(seed)


def train_epochs(
    model: nn.Module,
    n_samples: int,
    batch_losses: BatchLosses,
    settings: LoopSettings,
    rng: np.random.Generator,
    progress: Progress | None = None,
    label: str = "train",
    progress_lines: int | None = None,
    sampler: EpochSampler | None = None,
) -> dict[str, list[float]]:
    """Train `model` for `settings.epochs` over `n_samples` samples; returns each loss term's
    per-epoch mean (weighted by batch size), by name.

    `progress` gets a line ``[label] epoch e/E <term> <mean> ...`` every epoch, or about
    `progress_lines` lines over the run. The model is in train mode during the loop and left in
    eval mode. `sampler` replaces the epoch's shuffled batches (every sample once) with its own;
    the loss history is then the mean over the samples it drew."""
    if n_samples < 1:
        raise DatasetError(f"[{label}] nothing to train on ({n_samples} samples)")
    if settings.epochs < 0 or settings.batch_size < 1:
        raise PolicyConfigError(
            f"[{label}] epochs must be >= 0 and batch_size >= 1, got {settings.epochs} and "
            f"{settings.batch_size}"
        )
    optimiser = torch.optim.AdamW(
        model.parameters(), lr=settings.learning_rate, weight_decay=settings.weight_decay
    )
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max(settings.epochs, 1))
    every = 1 if progress_lines is None else max(1, settings.epochs // max(progress_lines, 1))
    history: dict[str, list[float]] = {}
    model.train()
    for epoch in range(settings.epochs):
        if sampler is None:
            order = rng.permutation(n_samples)
            batches: Sequence[np.ndarray] = [order[start : start + settings.batch_size]
                                             for start in range(0, n_samples, settings.batch_size)]
        else:
            batches = sampler(epoch)
        sums: dict[str, float] = {}
        drawn = 0
        for idx in batches:
            drawn += len(idx)
            terms = batch_losses(idx)
            if not terms:
                raise PolicyConfigError(f"[{label}] the batch loss returned no terms")
            objective = next(iter(terms.values()))
            optimiser.zero_grad(set_to_none=True)
            objective.backward()
            optimiser.step()
            for name, value in terms.items():
                sums[name] = sums.get(name, 0.0) + float(value.detach()) * len(idx)
        schedule.step()
        for name, total in sums.items():
            history.setdefault(name, []).append(total / max(drawn, 1))
        if progress is not None and (epoch + 1) % every == 0:
            progress(f"[{label}] epoch {epoch + 1}/{settings.epochs} {_describe(history)}")
    model.eval()
    return history


def _describe(history: dict[str, list[float]]) -> str:
    """``objective 1.2345 (term 0.1234, ...)`` for the latest epoch."""
    (name, values), *others = history.items()
    text = f"{name} {values[-1]:.4f}"
    if others:
        text += " (" + ", ".join(f"{other} {vals[-1]:.4f}" for other, vals in others) + ")"
    return text
