"""The task policy's workflow behind `tandem train policy`: demonstrations (from storage, or
scripted in simulation for development), training, the checkpoint with its data and metrics in
the metadata; and the arm/hand enhancement's ablation on the same data and seed."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from policies.task.checkpoint import default_task_path, save_task_policy
from policies.task.constants import SIM_FIRST_SEED
from policies.task.dataset import Demonstration
from policies.task.training import TaskTrainConfig, TaskTrainReport, train_task_policy

if TYPE_CHECKING:
    from storage.db import Database
    from storage.objectstore import ObjectStore

Progress = Callable[[str], None]


@dataclass(frozen=True)
class TaskTrainResult:
    """Where the checkpoint went and how training went."""

    path: str
    version: str
    data: dict[str, Any]  # what the demonstrations were
    report: TaskTrainReport


def stored_demonstrations(database: Database, object_store: ObjectStore, task: str, robot: str,
                          modes: Sequence[str], limit: int | None,
                          progress: Progress | None = None
                          ) -> tuple[list[Demonstration], dict[str, Any]]:
    """Successful recorded episodes from the storage given."""
    from policies.task.recorded import recorded_demonstrations

    return recorded_demonstrations(database, object_store, task, robot, modes, limit, progress)


def sim_demonstrations(task: str, robot: str, attempts: int, first_seed: int = SIM_FIRST_SEED,
                       progress: Progress | None = None, wanted: int | None = None
                       ) -> tuple[list[Demonstration], dict[str, Any]]:
    """Scripted demonstrations over `attempts` consecutive seeds (`wanted`: the first that
    many successful ones)."""
    from policies.task.sim_demos import scripted_demonstrations

    return scripted_demonstrations(task, robot, range(first_seed, first_seed + attempts),
                                   progress=progress, wanted=wanted)


def train_and_save(demos: Sequence[Demonstration], data: dict[str, Any], task: str, robot: str,
                   config: TaskTrainConfig | None = None, out: Path | None = None,
                   progress: Progress | None = None) -> TaskTrainResult:
    """Train on `demos`; write the checkpoint (default: the shipped path of `task`)."""
    config = config or TaskTrainConfig()
    steps = sum(d.n_steps for d in demos)
    if progress is not None:
        terms = [t for t in config.losses.active() if config.net.enhance or t != "parts"]
        progress(f"[policy] {len(demos)} demonstrations, {steps} steps; ensemble of "
                 f"{config.net.members}, enhancement {'on' if config.net.enhance else 'off'}, "
                 f"losses {', '.join(terms)}")
    started = time.perf_counter()
    ensemble, report = train_task_policy(demos, task, robot, config, progress)
    path = out or default_task_path(task)
    metadata: dict[str, Any] = {
        "trained_on": data, "demonstrations": len(demos), "steps": steps,
        "train_report": asdict(report), "held_out": report.held_out,
        "train_seconds": time.perf_counter() - started,
    }
    version = save_task_policy(path, ensemble, metadata)
    if progress is not None:
        progress(f"[policy] saved {path} ({version})")
    return TaskTrainResult(str(path), version, data, report)


def ablation_path(path: Path) -> Path:
    """Where the plain network of an ablation goes: beside the enhanced one."""
    return path.with_name(f"{path.stem}_plain{path.suffix}")


def train_ablation(demos: Sequence[Demonstration], data: dict[str, Any], task: str, robot: str,
                   config: TaskTrainConfig, out: Path, progress: Progress | None = None
                   ) -> tuple[TaskTrainResult, TaskTrainResult]:
    """The enhanced network and the plain one on the same demonstrations, split and seed."""
    enhanced = train_and_save(demos, data, task, robot,
                              replace(config, net=replace(config.net, enhance=True)), out,
                              progress)
    plain = train_and_save(demos, data, task, robot,
                           replace(config, net=replace(config.net, enhance=False)),
                           ablation_path(out), progress)
    return enhanced, plain
