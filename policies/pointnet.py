"""PointNet: a per-point MLP followed by a max over points, so the feature of a cloud does not
depend on the order of its points (Qi et al., CVPR 2017, the encoder both seeds' networks use).

We leave out PointNet's input/feature transform nets (T-Net): our clouds are already expressed in
the frame that matters (the robot base frame; the scorer's, the candidate palm frame), and the
switcher ablation "camera-frame point cloud" measures exactly what a frame change costs, so
learning an alignment would blur that comparison.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from policies.errors import PolicyConfigError
from policies.layers import mlp


class PointNetEncoder(nn.Module):
    """(B, N, 3) points -> (B, widths[-1]) global feature, permutation invariant in N.

    The encoder of all three networks (switcher, grasp CVAE, grasp scorer); each scales its
    clouds before calling it, with statistics of its own training data."""

    def __init__(self, widths: Sequence[int] = (64, 128, 256), in_dim: int = 3) -> None:
        super().__init__()
        if not widths:
            raise PolicyConfigError("PointNetEncoder needs at least one layer width")
        self.point_mlp = mlp([in_dim, *widths])
        self.in_dim = in_dim
        self.out_dim = int(widths[-1])

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        if points.ndim != 3 or points.shape[-1] != self.in_dim:
            raise PolicyConfigError(
                f"expected points of shape (B, N, {self.in_dim}), got {tuple(points.shape)}")
        # `amax`, not `max(dim=1).values`: the same values, but `max` also computes the
        # arg-max indices, which made it ~15x slower on CPU (0.49 vs 0.03 ms for 32 clouds of
        # 64 points x 128 features) and a sixth of a grasp proposal.
        return self.point_mlp(points).amax(dim=1)
