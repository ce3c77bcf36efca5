"""Training the grasp CVAE (reconstruction + KL on the simulated grasps that lifted) and the grasp
scorer (BCE on every lift test, see `policies.grasp.scorer`)."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
from torch import nn

from policies.errors import DatasetError
from policies.grasp.cvae import GraspCVAE, cvae_loss
from policies.grasp.dataset import GraspDataset
from policies.grasp.hand_pose import encode_hand_poses
from policies.grasp.scorer import GraspScorer, clouds_in_palm_frames
from policies.runtime import limit_torch_threads
from policies.training import Progress, seeded_generator, train_epochs


@dataclass(frozen=True)
class GraspTrainConfig:
    """Optimisation settings for the CVAE."""

    epochs: int = 150
    batch_size: int = 128
    learning_rate: float = 1e-3
    weight_decay: float = 0.0  # none: the KL term already regularises the latent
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
    """Fit a `GraspCVAE` to the grasps of `dataset` that lifted."""
    dataset = dataset.successes()
    if len(dataset) < 2:
        raise DatasetError(f"need at least 2 grasps to train on, got {len(dataset)}")
    limit_torch_threads(config.threads)
    rng = seeded_generator(config.seed)
    started = time.perf_counter()
    points_np, poses_np = dataset.centred_points(), dataset.pose_vectors()
    model = GraspCVAE(poses_np.shape[1], config.latent_dim, config.point_widths, config.hidden)
    model.fit_normalization(points_np, poses_np)
    points, poses = torch.from_numpy(points_np), torch.from_numpy(poses_np)

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        batch_points = points[idx]
        if config.point_jitter > 0:
            batch_points = batch_points + config.point_jitter * torch.randn_like(batch_points)
        recon, mu, logvar = model(batch_points, poses[idx])
        loss, reconstruction, kl = cvae_loss(model, recon, poses[idx], mu, logvar, config.kl_weight)
        return {"loss": loss, "reconstruction": reconstruction, "kl": kl}

    history = train_epochs(model, len(dataset), batch_losses, config, rng, progress, "grasp", 15)
    report = GraspTrainReport(
        n_grasps=len(dataset),
        n_objects=len(set(dataset.object_ids.tolist())),
        epoch_losses=history.get("loss", []),
        epoch_reconstruction=history.get("reconstruction", []),
        epoch_kl=history.get("kl", []),
        seconds=time.perf_counter() - started,
        config=asdict(config),
    )
    return model, report


@dataclass(frozen=True)
class GraspScorerTrainConfig:
    """Optimisation settings for the grasp scorer (BCE on every lift test)."""

    epochs: int = 60
    batch_size: int = 128
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    n_points: int = 64  # cloud points per candidate, drawn afresh every batch from the stored 256
    point_jitter: float = 0.002  # metres of Gaussian noise on training clouds
    pose_jitter: float = 0.002  # metres of noise on the wrist position (a grasp is never exact)
    validation_fraction: float = 0.2  # of the train objects, held out to measure the scorer
    seed: int = 0
    threads: int = 1


@dataclass(frozen=True)
class GraspScorerReport:
    """Sizes, losses and held-out-object accuracy of one scorer training run."""

    n_tests: int
    n_lifted: int
    validation_objects: list[str] = field(default_factory=list)
    validation_accuracy: float | None = None  # at p = 0.5, scorer fit without those objects
    validation_auc: float | None = None
    validation_precision_at_half: float | None = None  # lift rate among tests rated >= 0.5
    validation_base_rate: float | None = None  # lift rate of all their tests
    # threshold -> [share of tests accepted, lift rate among them], on the validation objects
    validation_by_threshold: dict[str, list[float]] = field(default_factory=dict)
    epoch_losses: list[float] = field(default_factory=list)
    seconds: float = 0.0
    config: dict = field(default_factory=dict)


def _auc(scores: np.ndarray, labels: np.ndarray) -> float | None:
    positives, negatives = scores[labels], scores[~labels]
    if len(positives) == 0 or len(negatives) == 0:
        return None
    # Probability a random success outranks a random failure (ties count half).
    greater = (positives[:, None] > negatives[None, :]).mean()
    ties = (positives[:, None] == negatives[None, :]).mean()
    return float(greater + 0.5 * ties)


def _fit_scorer(
    dataset: GraspDataset, config: GraspScorerTrainConfig, progress: Progress | None
) -> tuple[GraspScorer, list[float]]:
    rng = seeded_generator(config.seed)
    poses_all = dataset.pose_vectors()
    scorer = GraspScorer(poses_all.shape[1], n_points=config.n_points)
    scorer.fit_normalization(poses_all)
    labels = torch.from_numpy(dataset.lifted.astype(np.float32))  # type: ignore[union-attr]
    positives = float(labels.sum())
    # Balance the classes so the 0.5 threshold means "as likely to lift as not".
    pos_weight = torch.tensor(max(len(labels) - positives, 1.0) / max(positives, 1.0))
    n_cloud = dataset.points.shape[1]

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        picks = rng.integers(0, n_cloud, (len(idx), config.n_points))
        clouds = dataset.points[idx[:, None], picks].astype(np.float64)
        clouds += rng.normal(0.0, config.point_jitter, clouds.shape)
        wrists = dataset.wrists[idx].copy()
        wrists[:, :3, 3] += rng.normal(0.0, config.pose_jitter, (len(idx), 3))
        palm = np.stack([
            clouds_in_palm_frames(c, w[None])[0] for c, w in zip(clouds, wrists, strict=True)
        ])
        poses = encode_hand_poses(wrists, dataset.fingers[idx], clouds.mean(axis=1))
        logits = scorer(torch.from_numpy(palm.astype(np.float32)),
                        torch.from_numpy(poses.astype(np.float32)))
        loss = nn.functional.binary_cross_entropy_with_logits(
            logits, labels[idx], pos_weight=pos_weight)
        return {"loss": loss}

    history = train_epochs(
        scorer, len(dataset), batch_losses, config, rng, progress, "grasp-scorer", 6)
    return scorer, history.get("loss", [])


def _validation_split(object_ids: np.ndarray, fraction: float, seed: int) -> list[str]:
    unique = sorted(set(object_ids.tolist()))
    order = np.random.default_rng(seed).permutation(len(unique))
    return sorted(unique[i] for i in order[: max(1, round(fraction * len(unique)))])


def train_grasp_scorer(
    dataset: GraspDataset,
    config: GraspScorerTrainConfig = GraspScorerTrainConfig(),
    progress: Progress | None = None,
) -> tuple[GraspScorer, GraspScorerReport]:
    """Fit a `GraspScorer` to every lift test of `dataset` (successes and failures).

    First a scorer is fit without `validation_fraction` of the objects and measured on theirs
    (accuracy, AUC, lift rate of the tests it accepts); then the shipped one is fit on all.
    Returns (scorer, `GraspScorerReport`)."""
    lifted = dataset.lifted
    if len(dataset) < 2 or lifted.all() or not lifted.any():  # type: ignore[union-attr]
        raise DatasetError("the scorer needs lift tests that failed and ones that lifted")
    limit_torch_threads(config.threads)
    started = time.perf_counter()
    held = _validation_split(dataset.object_ids, config.validation_fraction, config.seed)
    is_held = np.isin(dataset.object_ids, held)
    accuracy = auc = precision = base = None
    by_threshold: dict[str, list[float]] = {}
    if is_held.any() and (~is_held).any():
        probe, _ = _fit_scorer(dataset.subset(~is_held), config, None)
        part = dataset.subset(is_held)
        scores = np.concatenate([
            GraspScorer.probability(probe, cloud, wrist[None], fingers[None])
            for cloud, wrist, fingers in zip(part.points, part.wrists, part.fingers, strict=True)
        ])
        labels = part.lifted.astype(bool)  # type: ignore[union-attr]
        accuracy = float(((scores >= 0.5) == labels).mean())
        auc = _auc(scores, labels)
        accepted = scores >= 0.5
        precision = float(labels[accepted].mean()) if accepted.any() else None
        base = float(labels.mean())
        by_threshold = {}
        for threshold in (0.5, 0.6, 0.7, 0.8, 0.85, 0.9):
            taken = scores >= threshold
            by_threshold[f"{threshold:.2f}"] = [
                float(taken.mean()), float(labels[taken].mean()) if taken.any() else float("nan")
            ]
        if progress is not None:
            progress("[grasp-scorer] validation threshold -> (accepted, lift rate): " + ", ".join(
                f"{t}: ({a:.2f}, {r:.2f})" for t, (a, r) in by_threshold.items()))
            progress(
                f"[grasp-scorer] held-out train objects {held}: accuracy {accuracy:.2f}, AUC "
                f"{auc if auc is None else round(auc, 3)}, lift rate {base:.2f} -> "
                f"{precision if precision is None else round(precision, 2)} among accepted"
            )
    scorer, losses = _fit_scorer(dataset, config, progress)
    report = GraspScorerReport(
        n_tests=len(dataset), n_lifted=int(lifted.sum()), validation_objects=held,  # type: ignore[union-attr]
        validation_accuracy=accuracy, validation_auc=auc, validation_precision_at_half=precision,
        validation_base_rate=base, validation_by_threshold=by_threshold, epoch_losses=losses,
        seconds=time.perf_counter() - started, config=asdict(config),
    )
    return scorer, report
