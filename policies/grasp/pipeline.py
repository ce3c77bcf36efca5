"""End-to-end grasp workflow behind `tandem train grasp` and `tandem eval grasp`: synthesise
grasps over the train objects, train the CVAE (on the lifts) and the grasp scorer (on every lift
test), and measure success on held-out objects."""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

from policies.grasp.checkpoint import default_grasp_path, save_grasp_model
from policies.grasp.dataset import GraspDataset
from policies.grasp.evaluation import GraspEvaluation, evaluate_grasping
from policies.grasp.policy import GraspPolicy
from policies.grasp.synthesis import SynthesisConfig, synthesize_in_workers
from policies.grasp.training import (
    GraspScorerTrainConfig,
    GraspTrainConfig,
    train_grasp_cvae,
    train_grasp_scorer,
)
from sim.assets import TANDEM_DATA_DIR

Progress = Callable[[str], None]


def dataset_path(config: SynthesisConfig, robot: str) -> Path:
    """Where a synthesis run's dataset is kept (under the data dir, not in git)."""
    extra = f"_x{config.extra_objects_per_family}" if config.extra_objects_per_family else ""
    return TANDEM_DATA_DIR / "data" / (
        f"grasps_{config.task}_{robot}_top{round(100 * config.top_fraction)}"
        f"_p{config.placements_per_object}_t{config.trials_per_placement}{extra}"
        f"_e{plan_digest(config)}_s{config.seed}.npz"
    )


def plan_digest(config: SynthesisConfig) -> str:
    """Eight hex digits naming the lift tests' executor plan: what counts as a lift depends on
    it, so lift tests run under another plan are another dataset."""
    text = json.dumps(asdict(config.executor), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:8]


def train_objects() -> list[str]:
    """Ids of the object set's train split."""
    from sim.objects import objects_in_split

    return [o.object_id for o in objects_in_split("train")]


def synthesis_object_ids(config: SynthesisConfig) -> list[str]:
    """What a synthesis run lift-tests on: the train split, then `config`'s synthesis objects."""
    from sim.objects import synthesis_objects

    extra = synthesis_objects(config.extra_objects_per_family)
    return train_objects() + [o.object_id for o in extra]


def held_out_objects() -> list[str]:
    """Ids of the object set's held-out split."""
    from sim.objects import objects_in_split

    return [o.object_id for o in objects_in_split("held_out")]


def grasp_dataset(
    config: SynthesisConfig, robot: str = "xarm7_ability", workers: int = 2,
    resynthesize: bool = False, progress: Progress | None = None,
) -> GraspDataset:
    """The synthesised dataset for `config`: cached, or synthesised now (minutes)."""
    path = dataset_path(config, robot)
    if path.is_file() and not resynthesize:
        if progress:
            progress(f"[grasp-data] using cached synthesis {path}")
        return GraspDataset.load(path)
    objects = synthesis_object_ids(config)
    if progress:
        progress(
            f"[grasp-data] synthesising over {len(objects)} objects "
            f"({config.extra_objects_per_family} synthesis objects per family) x "
            f"{config.placements_per_object} placements x {config.trials_per_placement} trials "
            f"in {workers} workers"
        )
    started = time.perf_counter()
    dataset = synthesize_in_workers(objects, config, robot, workers)
    dataset.metadata["synthesis"]["wall_seconds"] = time.perf_counter() - started
    dataset.save(path)
    if progress:
        s = dataset.metadata["synthesis"]
        progress(
            f"[grasp-data] {s['successes']} grasps lifted out of {s['lift_tests']} lift tests "
            f"({s['samples']} samples) in {s['wall_seconds']:.0f} s -> {path}"
        )
    return dataset


@dataclass(frozen=True)
class GraspTrainResult:
    """Where the trained policy went and how training went."""

    path: str
    version: str
    n_grasps: int
    n_objects: int
    train_seconds: float
    final_loss: float
    final_reconstruction: float
    final_kl: float
    scorer: dict | None = None  # the scorer's report (held-out-object accuracy, AUC), if trained


def train_grasp_policy(
    dataset: GraspDataset,
    config: GraspTrainConfig | None = None,
    out: Path | None = None,
    progress: Progress | None = None,
    scorer_config: GraspScorerTrainConfig | None = None,
) -> GraspTrainResult:
    """Train the CVAE on `dataset`'s lifts and, when it also holds failed lift tests, the grasp
    scorer on all of them; save both (default: the shipped checkpoint path)."""
    config = config or GraspTrainConfig()
    model, report = train_grasp_cvae(dataset, config, progress)
    scorer = scorer_report = None
    if not dataset.lifted.all():  # type: ignore[union-attr]
        scorer_config = scorer_config or GraspScorerTrainConfig(
            seed=config.seed, threads=config.threads)
        scorer, scorer_report = train_grasp_scorer(dataset, scorer_config, progress)
    path = out or default_grasp_path()
    scorer_summary = None
    if scorer_report is not None:
        scorer_summary = asdict(scorer_report)
        scorer_summary.pop("epoch_losses")
        scorer_summary["final_loss"] = scorer_report.epoch_losses[-1]
    version = save_grasp_model(path, model, {
        "synthesis": dataset.metadata.get("synthesis", {}),
        # How the lift tests were run (objects, placements, executor plan): a checkpoint must say
        # what its data was, since the executor's plan changes what counts as a lift.
        "synthesis_config": dataset.metadata.get("config"),
        "train_report": asdict(report),
        "scorer_report": scorer_summary,
    }, scorer)
    return GraspTrainResult(
        str(path), version, report.n_grasps, report.n_objects, report.seconds,
        report.epoch_losses[-1], report.epoch_reconstruction[-1], report.epoch_kl[-1],
        scorer_summary,
    )


def evaluate_grasp_methods(
    checkpoint: Path | None = None,
    methods: Sequence[str] = ("cvae", "heuristic"),
    modes: Sequence[str] = ("autonomous", "shared"),
    trials_per_object: int = 5,
    seed: int = 0,
    robot: str = "xarm7_ability",
    objects: Sequence[str] | None = None,
    progress: Progress | None = None,
    retries: int = 0,
    operator: str = "side",
) -> list[GraspEvaluation]:
    """Table II in simulation: every (method, mode) on the held-out objects (`retries`: also
    count closed-loop retries, apart from first attempts; `operator`: the style of the shared
    mode's simulated operator, see `policies.grasp.operator_pregrasp`)."""
    from typing import get_args

    from policies.errors import PolicyInputError
    from policies.grasp.evaluation import Method, Mode
    from policies.grasp.operator_pregrasp import OperatorPregraspModel
    from policies.runtime import limit_torch_threads
    from sim.workcell import Workcell

    checks = ((methods, "method", get_args(Method)), (modes, "mode", get_args(Mode)))
    for given, kind, valid in checks:
        unknown = [v for v in given if v not in valid]
        if unknown or not given:
            raise PolicyInputError(f"unknown grasp evaluation {kind} {unknown or given!r}; "
                                   f"valid: {', '.join(valid)}")
    if retries < 0:
        raise PolicyInputError(f"retries must be >= 0, got {retries}")
    operator_model = OperatorPregraspModel(style=operator)  # checks the style
    limit_torch_threads(1)
    policy = GraspPolicy.load(checkpoint, robot) if "cvae" in methods else None
    objects = list(objects) if objects is not None else held_out_objects()
    results = []
    with Workcell("pick_place", robot) as workcell:
        for method in methods:
            for mode in modes:
                results.append(evaluate_grasping(
                    workcell, objects, method, mode, policy,  # type: ignore[arg-type]
                    trials_per_object=trials_per_object, seed=seed, progress=progress,
                    retries=retries, operator_model=operator_model,
                ))
    return results
