"""Behaviour cloning of a task policy: an ensemble of `TaskNet` members on demonstrations.

Demonstrations are split by episode (`policies.task.dataset`); every member trains on the same
batches in the shared loop (`policies.training`), each from its own initialisation and with its
own bootstrap weights: each demonstration weighs Poisson(1) times in a member's loss (the online
bootstrap; by episode, since a demonstration's steps are not independent samples), so members
disagree where the data is thin, which is what the uncertainty estimate reads.

The held-out metrics (the learned component's offline figures; autonomous success is
`policies.task.evaluation`'s): the ensemble mean's error of the next step (the end effector's
translation, mm RMS, and rotation, rad RMS; the hand's targets, rad RMS), the cosine between the
predicted and the demonstrated translation, the closure accuracy and the members' disagreement.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np
import torch

from policies.distributed import Parallel
from policies.errors import DatasetError
from policies.runtime import limit_torch_threads
from policies.task.arm_space import MOTION_DIM, ArmSpace
from policies.task.dataset import (
    Demonstration,
    EpisodeArrays,
    Samples,
    aux_dim,
    episode_arrays,
    split_demonstrations,
    stack_samples,
)
from policies.task.features import InputSpec, ObjectInput, input_spec_for
from policies.task.losses import STILL_M, LossConfig, Targets, per_sample_terms, weighted_total
from policies.task.model import NetConfig, TaskEnsemble
from policies.task.weighting import (
    Weighting,
    mass_by_class,
    sampling_weights,
    steps_by_class,
)
from policies.training import EpochSampler, Progress, seeded_generator, train_epochs
from sim.robots.specs import get_robot_spec


@dataclass(frozen=True)
class TaskTrainConfig:
    """Optimisation, network and loss settings (the shipped checkpoint's: docs/benchmarks.md)."""

    epochs: int = 40
    batch_size: int = 256
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    seed: int = 0
    threads: int = 1
    object_input: ObjectInput | Literal["auto"] = "auto"
    n_points: int = 32
    net: NetConfig = field(default_factory=NetConfig)
    losses: LossConfig = field(default_factory=LossConfig)
    bootstrap: bool = True
    input_noise: float = 0.3  # std of Gaussian noise on the input vector, in its standard units
    held_out_fraction: float = 0.2
    weighting: Weighting = "uniform"  # how steps are sampled (`policies.task.weighting`)


@dataclass(frozen=True)
class TaskTrainReport:
    """Sizes, losses, held-out metrics and time of one training run."""

    n_train: int  # demonstrations
    n_held_out: int
    train_steps: int
    held_out_steps: int
    object_input: str
    epoch_losses: dict[str, list[float]] = field(default_factory=dict)
    held_out: dict[str, float] = field(default_factory=dict)
    seconds: float = 0.0
    config: dict[str, Any] = field(default_factory=dict)
    sampling: dict[str, Any] = field(default_factory=dict)  # steps and sampling mass by class
    init: str = "scratch"  # or "fine-tune": from a trained ensemble's weights and statistics
    processes: int = 1  # data-parallel processes (`policies.distributed`)


def _targets(samples: Samples, idx: np.ndarray, ensemble: TaskEnsemble,
             device: torch.device | str = "cpu") -> Targets:
    chunk = torch.from_numpy(samples.chunks[idx]).to(device)
    proposal = has = None
    if samples.proposals is not None:
        raw = samples.proposals[idx]
        known = np.all(np.isfinite(raw), axis=1)
        proposal = (torch.from_numpy(np.where(known[:, None], raw, 0.0).astype(np.float32))
                    .to(device) - ensemble.output_mean) / ensemble.output_std
        has = torch.from_numpy(known.astype(np.float32)).to(device)
    return Targets(
        chunk=(chunk - ensemble.output_mean) / ensemble.output_std,
        arm_motion=chunk[..., :3],
        closed=torch.from_numpy(samples.closed[idx]).to(device),
        aux=(torch.from_numpy(samples.aux[idx]).to(device) - ensemble.aux_mean)
        / ensemble.aux_std,
        proposal=proposal, has_proposal=has)


def epoch_sampler(n: int, probabilities: np.ndarray | None, batch_size: int, seed: int,
                  parallel: Parallel) -> EpochSampler | None:
    """Each epoch's batches for this process: `n` draws by `probabilities` (with replacement),
    or a permutation of the `n` samples when None; global batches of `batch_size`, each split
    across the processes. None where the shared loop's own shuffle does the same (one process,
    no weights). Its generator is seeded by (seed, epoch) alone, so every process draws the
    same global batches however much randomness its own loss used."""
    if probabilities is None and not parallel.distributed:
        return None

    def batches(epoch: int) -> list[np.ndarray]:
        rng = np.random.default_rng([seed, 1, epoch])
        order = (rng.permutation(n) if probabilities is None
                 else rng.choice(n, size=n, replace=True, p=probabilities))
        return [parallel.shard(order[start:start + batch_size])
                for start in range(0, n, batch_size)]

    return batches


def _bootstrap_weights(n_members: int, n_episodes: int, enabled: bool,
                       rng: np.random.Generator) -> np.ndarray:
    """(K, E) per-member episode weights: Poisson(1), none all zero; ones when disabled."""
    if not enabled:
        return np.ones((n_members, n_episodes), dtype=np.float32)
    weights = rng.poisson(1.0, (n_members, n_episodes)).astype(np.float32)
    for k in range(n_members):
        while weights[k].sum() == 0:
            weights[k] = rng.poisson(1.0, n_episodes)
    return weights


def build_arrays(demos: Sequence[Demonstration], spec: InputSpec, arm: ArmSpace, chunk: int,
                 seed: int) -> list[EpisodeArrays]:
    """Network inputs and targets of every usable demonstration."""
    out = [episode_arrays(d, spec, arm, chunk, seed) for d in demos]
    return [a for a in out if a is not None]


def train_task_policy(demos: Sequence[Demonstration], task: str, robot: str,
                      config: TaskTrainConfig = TaskTrainConfig(),
                      progress: Progress | None = None, *, init: TaskEnsemble | None = None,
                      parallel: Parallel | None = None) -> tuple[TaskEnsemble, TaskTrainReport]:
    """Train an ensemble on `demos`' train split; report on its held-out split.

    `init`: fine-tune that ensemble (a copy: its network, inputs and data statistics, which
    stay as they were so its weights keep their meaning) instead of a new one. `parallel`:
    this process's share of a data-parallel run (`policies.distributed`); every process must
    call this with the same demonstrations and config. The ensemble comes back on the CPU."""
    limit_torch_threads(config.threads)
    parallel = parallel or Parallel()
    if init is not None:
        if (init.task, init.robot) != (task, robot):
            raise DatasetError(f"cannot fine-tune a {init.task} policy for {init.robot} into a "
                               f"{task} policy for {robot}")
        config = replace(config, net=init.net, object_input=init.spec.object_input,
                         n_points=init.spec.n_points)
    if not config.net.enhance:  # a plain network has no part heads to train
        config = replace(config, losses=config.losses.without("parts"))
    rng = seeded_generator(config.seed)
    started = time.perf_counter()
    if not demos:
        raise DatasetError(f"no {task} demonstrations to train on")
    robot_spec = get_robot_spec(robot)
    train, held = split_demonstrations(demos, config.held_out_fraction)
    spec = init.spec if init is not None else input_spec_for(
        [f for d in train for f in d.frames], len(robot_spec.arm_joint_names),
        len(robot_spec.hand_joint_names), config.object_input, config.n_points)
    arm = ArmSpace(robot)
    train_arrays = build_arrays(train, spec, arm, config.net.chunk, config.seed)
    held_arrays = build_arrays(held, spec, arm, config.net.chunk, config.seed)
    if not train_arrays:
        raise DatasetError(f"none of the {len(train)} training demonstrations has a usable step")
    samples = stack_samples(train_arrays)
    if init is not None:
        ensemble = copy.deepcopy(init)
    else:
        ensemble = TaskEnsemble(task, robot, spec, aux_dim(spec), config.net)
        ensemble.fit_normalization(samples)
    device = torch.device(parallel.device)
    ensemble.to(device)
    vectors, clouds = ensemble.inputs(torch.from_numpy(samples.vectors).to(device),
                                      None if samples.clouds is None
                                      else torch.from_numpy(samples.clouds).to(device))
    weights = torch.from_numpy(_bootstrap_weights(config.net.members, len(train_arrays),
                                                  config.bootstrap, rng)[:, samples.episode]
                               ).to(device)
    move_std, move_mean = ensemble.output_std[:3], ensemble.output_mean[:3]
    classes = (samples.classes if samples.classes is not None
               else np.zeros(samples.n, np.int8))
    probabilities = sampling_weights(classes, config.weighting)
    uniform = bool(np.allclose(probabilities, 1.0 / samples.n))
    sampler = epoch_sampler(samples.n, None if uniform else probabilities, config.batch_size,
                            config.seed, parallel)
    losses = config.losses
    idle_heads = losses.closure == 0 or losses.aux_pose == 0 or (config.net.enhance
                                                                 and losses.parts == 0)
    model = parallel.wrap(ensemble, unused_parameters=idle_heads)

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        targets = _targets(samples, idx, ensemble, device)
        batch = vectors[idx]
        if config.input_noise > 0:  # a regulariser: nearby states, the same action
            batch = batch + config.input_noise * torch.from_numpy(
                rng.standard_normal(tuple(batch.shape)).astype(np.float32)).to(device)
        outputs = model(batch, None if clouds is None else clouds[idx])
        total = torch.zeros((), device=device)
        sums: dict[str, torch.Tensor] = {}
        for k, output in enumerate(outputs):
            motion = output.chunk[..., :3] * move_std + move_mean
            terms = per_sample_terms(output, targets, motion, config.losses)
            w = weights[k, idx]
            scale = w.sum().clamp(min=1.0)
            total = total + (weighted_total(terms, config.losses) * w).sum() / scale
            for name, values in terms.items():
                term = (values.detach() * w).sum() / scale
                sums[name] = sums.get(name, torch.zeros((), device=device)) + term
        n = len(outputs)
        return {"loss": total / n, **{name: value / n for name, value in sums.items()}}

    history = train_epochs(model, samples.n, batch_losses, config, rng, progress, "policy",
                           progress_lines=10, sampler=sampler)
    ensemble.to("cpu")
    ensemble.eval()
    held_metrics = held_out_metrics(ensemble, stack_samples(held_arrays)) if held_arrays else {}
    report = TaskTrainReport(
        n_train=len(train_arrays), n_held_out=len(held_arrays), train_steps=samples.n,
        held_out_steps=int(sum(a.n_steps for a in held_arrays)), object_input=spec.object_input,
        epoch_losses=history, held_out=held_metrics, seconds=time.perf_counter() - started,
        config=asdict(config),
        sampling={"weighting": config.weighting, "steps": steps_by_class(classes),
                  "mass": mass_by_class(probabilities, classes),
                  "with_proposal": int(np.sum(np.all(np.isfinite(samples.proposals), axis=1)))
                  if samples.proposals is not None else 0},
        init="scratch" if init is None else "fine-tune", processes=parallel.world_size)
    return ensemble, report


def held_out_metrics(ensemble: TaskEnsemble, samples: Samples) -> dict[str, float]:
    """The ensemble mean's errors on `samples` (first action of the chunk) and the members'
    disagreement (`policies.task.uncertainty`'s measure)."""
    from policies.task.uncertainty import disagreement

    raw, closure, standard = ensemble.predict(samples.vectors, samples.clouds)
    mean = raw.mean(axis=0)[:, 0]  # (S, 6 + n_hand): the next step
    target = samples.chunks[:, 0]
    error = mean - target
    move, goal = mean[:, :3], target[:, :3]
    moving = np.linalg.norm(goal, axis=1) > STILL_M
    cos = np.sum(move[moving] * goal[moving], axis=1) / np.maximum(
        np.linalg.norm(move[moving], axis=1) * np.linalg.norm(goal[moving], axis=1), 1e-12)
    closed = closure.mean(axis=0) > 0.5
    return {
        "arm_position_rms_mm": float(1000 * np.sqrt(np.mean(error[:, :3] ** 2))),
        "arm_rotation_rms_rad": float(np.sqrt(np.mean(error[:, 3:MOTION_DIM] ** 2))),
        "hand_rms_rad": float(np.sqrt(np.mean(error[:, MOTION_DIM:] ** 2))),
        "arm_direction_cos": float(cos.mean()) if cos.size else float("nan"),
        "closure_accuracy": float(np.mean(closed == (samples.closed > 0.5))),
        "uncertainty_mean": float(disagreement(standard[:, :, 0]).mean()),
        "steps": float(samples.n),
    }
