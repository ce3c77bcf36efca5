"""`SwitcherNet`: PointNet(object cloud) ⊕ robot state -> MLP -> switch logit (Neural Teleop
eq. 4-5). The sigmoid is applied outside the module so that training can use the numerically
stable `binary_cross_entropy_with_logits`.

Input normalisation lives in buffers of the module, so a checkpoint carries the statistics of the
data it was trained on and inference cannot forget to apply them. Clouds are normalised with one
global centre and scale (not per cloud): where the object is relative to the robot is exactly
what the switcher must see.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.errors import PolicyInputError
from policies.layers import MIN_STD, fit_standardisation, mlp
from policies.pointnet import PointNetEncoder
from policies.switcher.features import VARIANTS, SwitcherVariant, uses_points


class SwitcherNet(nn.Module):
    """Switch logit for a batch of frames: ``forward(points (B,N,3) | None, vector (B,D))``."""

    # Buffers (`register_buffer`): saved with the weights, set from the data, not trained.
    point_center: torch.Tensor
    point_scale: torch.Tensor
    vector_mean: torch.Tensor
    vector_std: torch.Tensor

    def __init__(
        self,
        variant: SwitcherVariant,
        vector_dim: int,
        point_widths: Sequence[int] = (32, 64, 128),
        head_widths: Sequence[int] = (128, 64),
        n_points: int = 128,
    ) -> None:
        super().__init__()
        if variant not in VARIANTS:
            raise PolicyInputError(f"unknown switcher variant {variant!r}")
        self.variant: SwitcherVariant = variant
        self.vector_dim = int(vector_dim)
        self.n_points = int(n_points)  # clouds are resampled to this many points
        self.point_widths = tuple(int(w) for w in point_widths)
        self.head_widths = tuple(int(w) for w in head_widths)
        self.encoder = PointNetEncoder(self.point_widths) if uses_points(variant) else None
        feature_dim = (self.encoder.out_dim if self.encoder else 0) + self.vector_dim
        self.head = mlp([feature_dim, *self.head_widths, 1])
        self.register_buffer("point_center", torch.zeros(3))
        self.register_buffer("point_scale", torch.ones(()))
        self.register_buffer("vector_mean", torch.zeros(self.vector_dim))
        self.register_buffer("vector_std", torch.ones(self.vector_dim))

    def config(self) -> dict[str, Any]:
        """Constructor arguments, for checkpoints."""
        return {
            "variant": self.variant,
            "vector_dim": self.vector_dim,
            "point_widths": list(self.point_widths),
            "head_widths": list(self.head_widths),
            "n_points": self.n_points,
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> SwitcherNet:
        """Rebuild a network from `config()` output."""
        return cls(
            config["variant"], config["vector_dim"], config["point_widths"], config["head_widths"],
            config["n_points"],
        )

    def fit_normalization(self, points: np.ndarray | None, vectors: np.ndarray) -> None:
        """Set input statistics from training data: clouds (…, N, 3), vectors (…, D)."""
        vectors = np.asarray(vectors, dtype=np.float64).reshape(-1, self.vector_dim)
        fit_standardisation(self.vector_mean, self.vector_std, vectors)
        if self.encoder is not None and points is not None:
            flat = np.asarray(points, dtype=np.float64).reshape(-1, 3)
            self.point_center.copy_(torch.from_numpy(flat.mean(axis=0)).float())
            self.point_scale.copy_(torch.tensor(max(float(flat.std()), MIN_STD)))

    def forward(self, points: torch.Tensor | None, vector: torch.Tensor) -> torch.Tensor:
        parts = []
        if self.encoder is not None:
            if points is None:
                raise PolicyInputError(f"the {self.variant!r} switcher needs a point cloud")
            parts.append(self.encoder((points - self.point_center) / self.point_scale))
        parts.append((vector - self.vector_mean) / self.vector_std)
        return self.head(torch.cat(parts, dim=-1)).squeeze(-1)
