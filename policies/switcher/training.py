"""Training the switcher: BCE between the predicted probability and the soft labels."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
import torch.nn.functional as F

from policies.runtime import limit_torch_threads
from policies.switcher.dataset import SwitcherEpisode, stack_frames
from policies.switcher.features import SwitcherVariant
from policies.switcher.model import SwitcherNet
from policies.training import Progress, seeded_generator, train_epochs


@dataclass(frozen=True)
class SwitcherTrainConfig:
    """Optimisation settings (the defaults are the shipped checkpoints': ~7 min per variant on
    two shared cores)."""

    epochs: int = 40
    batch_size: int = 256
    learning_rate: float = 2e-3
    weight_decay: float = 1e-5
    point_jitter: float = 0.002  # metres of Gaussian noise added to training clouds
    point_widths: tuple[int, ...] = (32, 64, 128)
    head_widths: tuple[int, ...] = (128, 64)
    n_points: int = 128  # points per cloud the network sees (episodes' clouds are subsampled)
    seed: int = 0
    threads: int = 1


@dataclass(frozen=True)
class SwitcherTrainReport:
    """What a training run did: sizes, losses per epoch and wall-clock time."""

    variant: str
    n_episodes: int
    n_frames: int
    epoch_losses: list[float] = field(default_factory=list)
    seconds: float = 0.0
    config: dict = field(default_factory=dict)


def train_switcher(
    episodes: Sequence[SwitcherEpisode],
    variant: SwitcherVariant = "default",
    config: SwitcherTrainConfig = SwitcherTrainConfig(),
    progress: Progress | None = None,
) -> tuple[SwitcherNet, SwitcherTrainReport]:
    """Train a `SwitcherNet` of `variant` on every frame of `episodes`."""
    limit_torch_threads(config.threads)
    rng = seeded_generator(config.seed)
    started = time.perf_counter()
    frames = stack_frames(episodes, variant, config.n_points)
    model = SwitcherNet(
        variant, frames.vectors.shape[1], config.point_widths, config.head_widths, config.n_points
    )
    model.fit_normalization(frames.points, frames.vectors)
    points = None if frames.points is None else torch.from_numpy(frames.points)
    vectors = torch.from_numpy(frames.vectors)
    labels = torch.from_numpy(frames.labels)

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        batch_points = None
        if points is not None:
            batch_points = points[idx]
            # Jitter and a random re-draw of the cloud's points: the camera never returns the
            # same samples twice, so the model must not rely on them.
            redraw = torch.from_numpy(
                rng.integers(0, batch_points.shape[1], size=batch_points.shape[:2]))
            batch_points = torch.gather(batch_points, 1, redraw.unsqueeze(-1).expand(-1, -1, 3))
            if config.point_jitter > 0:
                batch_points = batch_points + config.point_jitter * torch.randn_like(batch_points)
        logits = model(batch_points, vectors[idx])
        return {"bce": F.binary_cross_entropy_with_logits(logits, labels[idx])}

    n = labels.shape[0]
    history = train_epochs(model, n, batch_losses, config, rng, progress, f"switcher:{variant}")
    report = SwitcherTrainReport(
        variant=variant,
        n_episodes=len(episodes),
        n_frames=n,
        epoch_losses=history.get("bce", []),
        seconds=time.perf_counter() - started,
        config=asdict(config),
    )
    return model, report
