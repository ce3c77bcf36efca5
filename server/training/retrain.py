"""One retraining of a task policy on a dataset version, behind `tandem retrain`.

1. the dataset version (by name, id or hash prefix) from the index; one of another task, or
   smaller than the minimum (`DatasetTooSmall`: what it holds and what is needed) is refused
   before anything is read or written;
2. its demonstrations from the object store (`policies.task.versioned`: recordings checked
   against their frozen digests);
3. the start: ``scratch`` (a new ensemble), or ``current`` (fine-tuned from
   `server.policies.current.current_task_checkpoint`: its network, inputs and statistics);
4. training (`policies.task.training`) with the weighting asked for, on every process of a
   torchrun launch (`policies.distributed`), which must end with the same weights;
5. on the main process only: the checkpoint written atomically (`policies.checkpoints`: a
   temporary file renamed into place), uploaded (content-addressed), and in ONE transaction
   the new ``task_<task>`` version (metrics: dataset hash, config, start, held-out figures,
   sampling, log key; parent: the version fine-tuned from) and its `training_runs` row
   finished as succeeded. A job killed before that transaction registers nothing; its run
   row stays ``running`` for whoever supervises jobs to fail. A version is registered, never
   promoted here.
"""

from __future__ import annotations

import re
import tempfile
import time
import uuid
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from policies.distributed import Parallel, agree, parameter_digest
from policies.task.weighting import Weighting

Init = Literal["current", "scratch"]
ProgressSink = Callable[[int, int, str], None]
DEFAULT_MIN_EPISODES = 3
DEFAULT_MIN_STEPS = 200  # 10 s of control at 20 Hz
SCRATCH_EPOCHS, SCRATCH_LR = 40, 1e-3  # the shipped recipe (docs/benchmarks.md)
FINE_TUNE_EPOCHS, FINE_TUNE_LR = 20, 3e-4  # from trained weights: fewer, smaller steps
LOG_PREFIX = "training"  # the run's log goes to training/<run id>/log.txt in the store


class DatasetTooSmall(Exception):
    """The dataset version holds less than a retraining needs (nothing was registered)."""


class RetrainRefused(Exception):
    """A request that cannot run: another task's dataset, no checkpoint to fine-tune..."""


@dataclass(frozen=True)
class RetrainRequest:
    """What `tandem retrain` was asked."""

    task: str
    dataset: str  # name, id or content-hash prefix
    robot: str = "xarm7_ability"
    init: Init = "current"
    weighting: Weighting = "iwr"
    epochs: int | None = None  # default by init
    learning_rate: float | None = None
    batch_size: int = 256
    seed: int = 0
    members: int = 5  # scratch only: a fine-tune keeps its parent's network
    dagger_weight: float = 0.0  # the DAgger label's loss term (`policies.task.losses`)
    input_noise: float = 0.3
    threads: int = 1
    min_episodes: int = DEFAULT_MIN_EPISODES
    min_steps: int = DEFAULT_MIN_STEPS
    database_url: str | None = None
    object_store_url: str | None = None
    register: bool = True
    out: Path | None = None  # keep the checkpoint here too (default: only in the store)
    also: tuple[str, ...] = ()  # companions to retrain where their data accumulated
    switcher_min_new: int = 20
    switcher_epochs: int | None = None
    switcher_max_frame_error: float | None = None  # the switcher's gate (default 5.67 frames)


@dataclass
class RetrainResult:
    """What the run produced (the command's last line is `contract()`)."""

    policy_version_id: str | None
    label: str | None
    dataset_hash: str
    metrics: dict[str, Any]
    training_run_id: str | None = None
    parent: str | None = None
    checkpoint_key: str | None = None
    path: str | None = None
    seconds: float = 0.0
    log: list[str] = field(default_factory=list)
    companions: dict[str, Any] = field(default_factory=dict)

    def contract(self) -> dict[str, Any]:
        """The JSON object the scheduler reads: the four fields it relies on, then the rest."""
        return {"policy_version_id": self.policy_version_id, "label": self.label,
                "dataset_hash": self.dataset_hash, "metrics": self.metrics,
                "training_run_id": self.training_run_id, "parent": self.parent,
                "checkpoint_key": self.checkpoint_key, "path": self.path,
                "seconds": round(self.seconds, 1), "companions": self.companions}


@dataclass(frozen=True)
class _Version:
    id: str
    name: str
    content_hash: str
    task: str | None
    robot: str | None
    episodes: int
    steps: int
    steps_by_source: dict[str, int]
    manifest: dict[str, Any]


def finite(value: Any) -> Any:
    """`value` with NaN and infinities (not JSON) as None, for the index and the output."""
    if isinstance(value, float):
        return value if value == value and abs(value) != float("inf") else None
    if isinstance(value, dict):
        return {k: finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite(v) for v in value]
    return value


def find_version(database: Any, reference: str) -> _Version:
    """The dataset version `reference` names (StorageError when none)."""
    from storage.db.datasets import resolve_dataset

    with database.read() as tx:
        row = resolve_dataset(tx, reference)
        return _Version(str(row.id), row.name, row.content_hash or "", row.task, row.robot,
                        row.episode_count or 0, row.step_count or 0,
                        dict(row.steps_by_source or {}), dict(row.manifest or {}))


def check_version(version: _Version, request: RetrainRequest) -> None:
    """Refuse a version of another task or robot, one that is no version, or a too-small one."""
    if not version.content_hash or not version.manifest:
        raise RetrainRefused(f"dataset {version.name} is not a frozen version (no content hash); "
                             f"freeze one with `tandem datasets freeze --task {request.task}`")
    if (version.task, version.robot) != (request.task, request.robot):
        raise RetrainRefused(f"dataset {version.name} holds {version.task} on {version.robot}, "
                             f"not {request.task} on {request.robot}")
    if version.episodes < request.min_episodes or version.steps < request.min_steps:
        counts = ", ".join(f"{k} {v}" for k, v in version.steps_by_source.items()) or "none"
        raise DatasetTooSmall(
            f"dataset {version.name} ({version.content_hash[:12]}) holds {version.episodes} "
            f"episodes and {version.steps} steps (by source: {counts}); retraining needs at "
            f"least {request.min_episodes} episodes and {request.min_steps} steps "
            "(--min-episodes, --min-steps); nothing was trained or registered")


def retrain(request: RetrainRequest, parallel: Parallel,
            progress: ProgressSink | None = None) -> RetrainResult:
    """Run the retraining; on the main process the registered result (every process returns
    the same metrics). Raises DatasetTooSmall, RetrainRefused, PolicyError, StorageError."""
    from policies.task.versioned import version_demonstrations
    from server.policies.storage_access import open_server_storage

    started = time.perf_counter()
    log: list[str] = []
    report_to = progress if parallel.is_main else None
    database, store = open_server_storage(request.database_url, request.object_store_url)
    try:
        version = find_version(database, request.dataset)
        check_version(version, request)
        epochs = request.epochs if request.epochs is not None else (
            FINE_TUNE_EPOCHS if request.init == "current" else SCRATCH_EPOCHS)
        steps = _Steps(version.episodes + epochs + 2, report_to, log)
        steps.say(0, f"dataset {version.name} ({version.content_hash[:12]}): "
                     f"{version.episodes} episodes, {version.steps} steps")
        with tempfile.TemporaryDirectory(prefix="tandem-retrain-") as tmp:
            demos, data = version_demonstrations(store, version.manifest, steps.reading)
            init, parent = _start(request, database, store, Path(tmp), parallel)
            config = _config(request, epochs)
            run_id = _open_run(database, request, version, parent, config) \
                if parallel.is_main and request.register else None
            try:
                result = _train(request, version, demos, data, init, parent, config, parallel,
                                steps, Path(tmp), database, store, run_id)
            except BaseException as exc:
                if run_id is not None:
                    _fail_run(database, run_id, exc)
                raise
        if parallel.is_main and request.also:
            result.companions = _companions(request, database, store, steps)
    finally:
        database.close()
    result.seconds = time.perf_counter() - started
    result.log = log
    return result


def _companions(request: RetrainRequest, database: Any, store: Any, steps: _Steps
                ) -> dict[str, Any]:
    """The switcher (and grasp) beside the task policy: `server.training.companions`."""
    if not request.register:
        return {name: {"skipped": "--no-register"} for name in request.also}
    from server.training.companions import retrain_companions

    done = retrain_companions(request.also, database, store, request.task, request.robot,
                              switcher_min_new=request.switcher_min_new,
                              switcher_epochs=request.switcher_epochs,
                              switcher_max_frame_error=request.switcher_max_frame_error,
                              progress=lambda text: steps.say(steps.total, text))
    for name, what in done.items():
        steps.say(steps.total, f"{name}: " + (f"registered {what['label']}" if "label" in what
                                              else what["skipped"]))
    return done


class _Steps:
    """Progress as ``done/total text``: the recordings read, then the epochs, then saving and
    registering (the training loop's and the reader's own lines are translated)."""

    _COUNT = re.compile(r"(\d+)/(\d+)")

    def __init__(self, total: int, sink: ProgressSink | None, log: list[str]) -> None:
        self.total, self.sink, self.log, self.read = total, sink, log, 0

    def say(self, done: int, text: str) -> None:
        self.log.append(f"{done}/{self.total} {text}")
        if self.sink is not None:
            self.sink(min(done, self.total), self.total, text)

    def reading(self, message: str) -> None:
        match = self._COUNT.search(message)
        self.read = int(match.group(1)) if match else self.read
        self.say(self.read, message.removeprefix("[policy] "))

    def training(self, message: str) -> None:
        match = self._COUNT.search(message)
        epoch = int(match.group(1)) if match else 0
        self.say(self.read + epoch, message.removeprefix("[policy] "))


def _start(request: RetrainRequest, database: Any, store: Any, tmp: Path, parallel: Parallel
           ) -> tuple[Any, Any]:
    """(ensemble to fine-tune or None, the current checkpoint it came from or None)."""
    if request.init == "scratch":
        return None, None
    from policies.errors import CheckpointError
    from policies.task.checkpoint import load_task_policy
    from server.policies.current import current_task_checkpoint

    current = current_task_checkpoint(database, store, request.task, tmp / "current")
    labels = parallel.gather(current.label)
    if len(set(labels)) != 1:  # a version registered between the processes' looks
        raise RetrainRefused(f"the processes found different current versions: {labels}")
    try:
        ensemble, _ = load_task_policy(current.path, request.task, request.robot)
    except CheckpointError as exc:
        raise RetrainRefused(f"--init current: {exc}; or start from --init scratch") from exc
    return ensemble, current


def _config(request: RetrainRequest, epochs: int) -> Any:
    from policies.task.losses import LossConfig
    from policies.task.model import NetConfig
    from policies.task.training import TaskTrainConfig

    lr = request.learning_rate if request.learning_rate is not None else (
        FINE_TUNE_LR if request.init == "current" else SCRATCH_LR)
    return TaskTrainConfig(epochs=epochs, batch_size=request.batch_size, learning_rate=lr,
                           seed=request.seed, threads=request.threads,
                           input_noise=request.input_noise, weighting=request.weighting,
                           net=NetConfig(members=request.members),
                           losses=replace(LossConfig(), dagger=request.dagger_weight))


def _open_run(database: Any, request: RetrainRequest, version: _Version, parent: Any,
              config: Any) -> str:
    from policies.task.checkpoint import registry_kind
    from storage.db import create_training_run, start_training_run

    with database.transaction() as tx:
        run = create_training_run(
            tx, policy_kind=registry_kind(request.task), dataset_id=version.id,
            base_version_id=None if parent is None else parent.version_id,
            config={"init": request.init, "weighting": request.weighting,
                    "train": asdict(config), "dataset_hash": version.content_hash})
        start_training_run(tx, run.id)
        return str(run.id)


def _fail_run(database: Any, run_id: str, exc: BaseException) -> None:
    from storage.db import finish_training_run

    with database.transaction() as tx:
        finish_training_run(tx, run_id, status="failed",
                            error=f"{type(exc).__name__}: {exc}"[:2000])


def _train(request: RetrainRequest, version: _Version, demos: list[Any], data: dict[str, Any],
           init: Any, parent: Any, config: Any, parallel: Parallel, steps: _Steps, tmp: Path,
           database: Any, store: Any, run_id: str | None) -> RetrainResult:
    from policies.task.checkpoint import registry_kind, save_task_policy
    from policies.task.training import train_task_policy

    ensemble, report = train_task_policy(demos, request.task, request.robot, config,
                                         steps.training, init=init, parallel=parallel)
    digests = parallel.gather(parameter_digest(ensemble))
    if not agree(digests):
        raise RetrainRefused(f"the {parallel.world_size} processes ended with different "
                             f"weights ({', '.join(d[:12] for d in digests)})")
    metrics: dict[str, Any] = {
        "dataset": {"id": version.id, "name": version.name, "hash": version.content_hash,
                    "episodes": version.episodes, "steps": version.steps,
                    "steps_by_source": version.steps_by_source, "read": data},
        "init": {"mode": request.init, "from": None if parent is None else parent.label},
        "weighting": request.weighting, "sampling": report.sampling,
        "held_out": report.held_out, "train_seconds": round(report.seconds, 1),
        "final_loss": {k: v[-1] for k, v in report.epoch_losses.items() if v},
        "processes": parallel.world_size, "backend": parallel.backend, "device":
        parallel.device, "parameter_digests": digests, "config": report.config,
        "n_train": report.n_train, "n_held_out": report.n_held_out,
        "train_steps": report.train_steps, "training_run_id": run_id}
    result = RetrainResult(None, None, version.content_hash, metrics, run_id,
                           None if parent is None else parent.label)
    if not parallel.is_main:
        return result
    path = request.out or tmp / f"{registry_kind(request.task)}.pt"
    result.path = None if request.out is None else str(path)  # else only the store keeps it
    checkpoint_version = save_task_policy(path, ensemble, {
        "trained_on": {"dataset": version.name, "content_hash": version.content_hash},
        "retrain": {k: v for k, v in metrics.items() if k != "config"},
        "train_report": asdict(report)})
    metrics["checkpoint_version"] = checkpoint_version
    steps.say(steps.total - 1, f"saved {checkpoint_version}")
    if request.register:
        _register(database, store, request, result, path, parent, run_id, steps)
    steps.say(steps.total, f"registered {result.label}" if result.label else "not registered")
    return result


def _register(database: Any, store: Any, request: RetrainRequest, result: RetrainResult,
              path: Path, parent: Any, run_id: str | None, steps: _Steps) -> None:
    """Upload the checkpoint and the log, then the version and the run's end together."""
    from policies.task.checkpoint import registry_kind
    from server.policies.versions import checkpoint_key
    from storage.db import finish_training_run, register_policy_version

    kind = registry_kind(request.task)
    key = checkpoint_key(kind, path)
    if not store.exists(key):
        store.put_file(key, path)
    log_key = f"{LOG_PREFIX}/{run_id or uuid.uuid4()}/log.txt"
    store.put_bytes(log_key, ("\n".join(steps.log) + "\n").encode())
    result.metrics["log_key"] = log_key
    result.metrics = finite(result.metrics)
    with database.transaction() as tx:
        row = register_policy_version(
            tx, kind=kind, checkpoint_key=key, metrics=result.metrics,
            parent_id=None if parent is None else parent.version_id)
        if run_id is not None:
            finish_training_run(tx, run_id, status="succeeded", produced_version_id=row.id,
                                metrics={k: v for k, v in result.metrics.items()
                                         if k in ("held_out", "sampling", "final_loss",
                                                  "train_seconds", "processes")})
        result.policy_version_id, result.label = str(row.id), row.label
    result.checkpoint_key = key
