"""`GraspCVAE`: a conditional VAE over hand poses, conditioned on the object's point cloud
(Neural Teleop eq. 6). Encoder: (pose, cloud feature) -> mu, log sigma^2; decoder: (z, cloud
feature) -> pose. At run time only the decoder runs: K latent samples -> K grasp candidates.

The seed conditions on per-point SPConv features; we use a PointNet global feature over the
cloud centred on its centroid, which keeps the model small enough for a CPU and still sees the
object's shape and orientation (the cloud keeps base-frame axes). Pose targets are standardised
with training statistics held in buffers, so the checkpoint carries them.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.layers import MIN_STD, fit_standardisation, mlp
from policies.pointnet import PointNetEncoder


class GraspCVAE(nn.Module):
    """CVAE over (B, pose_dim) hand poses conditioned on (B, N, 3) centred clouds."""

    # Buffers (`register_buffer`): saved with the weights, set from the data, not trained.
    pose_mean: torch.Tensor
    pose_std: torch.Tensor
    point_scale: torch.Tensor

    def __init__(
        self,
        pose_dim: int,
        latent_dim: int = 8,
        point_widths: Sequence[int] = (64, 128, 256),
        hidden: Sequence[int] = (256, 256),
    ) -> None:
        super().__init__()
        self.pose_dim = int(pose_dim)
        self.latent_dim = int(latent_dim)
        self.point_widths = tuple(int(w) for w in point_widths)
        self.hidden = tuple(int(h) for h in hidden)
        self.points = PointNetEncoder(self.point_widths)
        feature = self.points.out_dim
        self.encoder = mlp([self.pose_dim + feature, *self.hidden, 2 * self.latent_dim])
        self.decoder = mlp([self.latent_dim + feature, *self.hidden, self.pose_dim])
        self.register_buffer("pose_mean", torch.zeros(self.pose_dim))
        self.register_buffer("pose_std", torch.ones(self.pose_dim))
        self.register_buffer("point_scale", torch.ones(()))

    def config(self) -> dict[str, Any]:
        """Constructor arguments, for checkpoints."""
        return {
            "pose_dim": self.pose_dim,
            "latent_dim": self.latent_dim,
            "point_widths": list(self.point_widths),
            "hidden": list(self.hidden),
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> GraspCVAE:
        """Rebuild a model from `config()` output."""
        return cls(
            config["pose_dim"], config["latent_dim"], config["point_widths"], config["hidden"]
        )

    def fit_normalization(self, centred_points: np.ndarray, poses: np.ndarray) -> None:
        """Set pose mean/std and the cloud scale from training data."""
        fit_standardisation(self.pose_mean, self.pose_std, poses)
        scale = float(np.asarray(centred_points, dtype=np.float64).std())
        self.point_scale.copy_(torch.tensor(max(scale, MIN_STD)))

    def cloud_feature(self, centred_points: torch.Tensor) -> torch.Tensor:
        """(B, N, 3) clouds centred on their centroid -> (B, F) features."""
        return self.points(centred_points / self.point_scale)

    def encode(
        self, poses: torch.Tensor, feature: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Posterior mean and log-variance of z for (B, pose_dim) poses."""
        normalised = (poses - self.pose_mean) / self.pose_std
        out = self.encoder(torch.cat([normalised, feature], dim=-1))
        return out[..., : self.latent_dim], out[..., self.latent_dim :]

    def decode(self, z: torch.Tensor, feature: torch.Tensor) -> torch.Tensor:
        """(B, latent) z and (B, F) features -> (B, pose_dim) poses (de-normalised)."""
        return self.decoder(torch.cat([z, feature], dim=-1)) * self.pose_std + self.pose_mean

    def forward(
        self, centred_points: torch.Tensor, poses: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Reconstruction (normalised units), mu and log-variance, for training."""
        feature = self.cloud_feature(centred_points)
        mu, logvar = self.encode(poses, feature)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
        recon = self.decoder(torch.cat([z, feature], dim=-1))
        return recon, mu, logvar

    @torch.inference_mode()
    def sample(
        self, centred_points: torch.Tensor, k: int, generator: torch.Generator | None = None
    ) -> torch.Tensor:
        """(k, pose_dim) poses for one (N, 3) or (1, N, 3) centred cloud, z ~ N(0, I)."""
        if centred_points.ndim == 2:
            centred_points = centred_points[None]
        feature = self.cloud_feature(centred_points).expand(k, -1)
        z = torch.randn(k, self.latent_dim, generator=generator)
        return self.decode(z, feature)


def cvae_loss(
    model: GraspCVAE,
    recon: torch.Tensor,
    poses: torch.Tensor,
    mu: torch.Tensor,
    logvar: torch.Tensor,
    kl_weight: float,
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(total, reconstruction, KL): squared error in normalised pose units (summed over
    dimensions, averaged over the batch) plus `kl_weight` times KL(q(z|pose, cloud) || N(0, I))."""
    target = (poses - model.pose_mean) / model.pose_std
    reconstruction = ((recon - target) ** 2).sum(dim=-1).mean()
    kl = (-0.5 * (1 + logvar - mu**2 - logvar.exp()).sum(dim=-1)).mean()
    return reconstruction + kl_weight * kl, reconstruction, kl
