"""Building blocks every policy network here is made of: plain MLP stacks, and input
standardisation whose statistics live in the module's buffers (so a checkpoint carries the
statistics of the data it was trained on and inference cannot forget to apply them)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

from policies.errors import PolicyConfigError

# A constant input (an unused joint, a finger always closed the same way) has std 0; flooring
# it keeps the division harmless instead of blowing the input up.
MIN_STD = 1e-3


def mlp(sizes: Sequence[int]) -> nn.Sequential:
    """Linear layers from ``sizes[0]`` through ``sizes[-1]`` with ReLU between them.

    No activation after the last layer: what follows is a logit, a normalised value or
    PointNet's max over points, and a ReLU there would clip half of its range to zero. The
    layers sit at even indices (0, 2, 4, ...), the index scheme of every shipped checkpoint."""
    sizes = [int(s) for s in sizes]
    if len(sizes) < 2 or min(sizes) < 1:
        raise PolicyConfigError(f"an MLP needs at least two positive layer sizes, got {sizes}")
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


def fit_standardisation(mean: torch.Tensor, std: torch.Tensor, samples: np.ndarray) -> None:
    """Copy the per-column mean and std (floored at `MIN_STD`) of (S, D) `samples` into the
    (D,) buffers `mean` and `std`, in place."""
    samples = np.asarray(samples, dtype=np.float64)
    if samples.ndim != 2 or samples.shape[1:] != tuple(mean.shape) or mean.shape != std.shape:
        raise PolicyConfigError(
            f"samples of shape {samples.shape} do not fit buffers of shape {tuple(mean.shape)}"
        )
    mean.copy_(torch.from_numpy(samples.mean(axis=0)).float())
    std.copy_(torch.from_numpy(np.maximum(samples.std(axis=0), MIN_STD)).float())
