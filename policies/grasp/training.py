"""Training the grasp CVAE: reconstruction + KL on successful simulated grasps."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field

import numpy as np
import torch

from policies.errors import DatasetError
from policies.grasp.cvae import GraspCVAE, cvae_loss
from policies.grasp.dataset import GraspDataset
from policies.runtime import limit_torch_threads

Progress = Callable[[str], None]


@dataclass(frozen=True)
class GraspTrainConfig:
    """Optimisation settings for the CVAE."""

    epochs: int = 150
    batch_size: int = 128
    learning_rate: float = 1e-3
    kl_weight: float = 0.05
    latent_dim: int = 8
    point_widths: tuple[int, ...] = (64, 128, 256)
    hidden: tuple[int, ...] = (256, 256)
    point_jitter: float = 0.002  # metres of Gaussian noise on training clouds
    seed: int = 0
    threads: int = 1


@dataclass(frozen=True)
class GraspTrainReport:
    """Sizes, per-epoch losses and wall-clock time of one training run."""

    n_grasps: int
    n_objects: int
    epoch_losses: list[float] = field(default_factory=list)
    epoch_reconstruction: list[float] = field(default_factory=list)
    epoch_kl: list[float] = field(default_factory=list)
    seconds: float = 0.0
    config: dict = field(default_factory=dict)


def train_grasp_cvae(
    dataset: GraspDataset,
    config: GraspTrainConfig = GraspTrainConfig(),
    progress: Progress | None = None,
) -> tuple[GraspCVAE, GraspTrainReport]:
    """Fit a `GraspCVAE` to every grasp of `dataset`."""
    if len(dataset) < 2:
        raise DatasetError(f"need at least 2 grasps to train on, got {len(dataset)}")
    limit_torch_threads(config.threads)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    started = time.perf_counter()
    points_np, poses_np = dataset.centred_points(), dataset.pose_vectors()
    model = GraspCVAE(poses_np.shape[1], config.latent_dim, config.point_widths, config.hidden)
    model.fit_normalization(points_np, poses_np)
    points, poses = torch.from_numpy(points_np), torch.from_numpy(poses_np)
    optimiser = torch.optim.Adam(model.parameters(), lr=config.learning_rate)
    schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max(config.epochs, 1))
    n = len(dataset)
    totals: list[float] = []
    recons: list[float] = []
    kls: list[float] = []
    model.train()
    for epoch in range(config.epochs):
        order = torch.from_numpy(rng.permutation(n))
        sums = np.zeros(3)
        for start in range(0, n, config.batch_size):
            idx = order[start : start + config.batch_size]
            batch_points = points[idx]
            if config.point_jitter > 0:
                batch_points = batch_points + config.point_jitter * torch.randn_like(batch_points)
            recon, mu, logvar = model(batch_points, poses[idx])
            loss, reconstruction, kl = cvae_loss(model, recon, poses[idx], mu, logvar, config.kl_weight)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            sums += np.array([float(loss.detach()), float(reconstruction.detach()), float(kl.detach())]) * len(idx)
        schedule.step()
        total, reconstruction, kl = sums / n
        totals.append(total)
        recons.append(reconstruction)
        kls.append(kl)
        if progress is not None and (epoch + 1) % max(1, config.epochs // 15) == 0:
            progress(
                f"[grasp] epoch {epoch + 1}/{config.epochs} loss {total:.4f} "
                f"(reconstruction {reconstruction:.4f}, kl {kl:.3f})"
            )
    model.eval()
    report = GraspTrainReport(
        n_grasps=n,
        n_objects=len(set(dataset.object_ids.tolist())),
        epoch_losses=totals,
        epoch_reconstruction=recons,
        epoch_kl=kls,
        seconds=time.perf_counter() - started,
        config=asdict(config),
    )
    return model, report
