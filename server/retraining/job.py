"""One retraining job, in a process of its own: ``python -m server.retraining.job <job id>``.

The scheduler (`server.retraining.scheduler`) starts it for a job it claimed, with the server's
``TANDEM_*`` settings in its environment and a pipe on its stdin. Steps, each reported to the
job's row (progress, log tail):

1. freeze a dataset version of the task's episodes (`storage.dataset_versions`); one holding an
   episode recorded on a gate seed is refused (the gate seeds must never be trained on);
2. run the retraining command (`RetrainSettings.command`: ``python -m server.cli retrain
   --task T --dataset ID ...``), reading its ``progress <done>/<total> <text>`` lines; its last
   stdout line is a JSON object naming the version it registered; exit 2 means the dataset is
   too small (it registered nothing);
3. check that version: of the task's kind, its checkpoint in the object store and loadable;
4. the gate (`server.retraining.gate`) against the promoted version on the gate seeds; promote,
   or record the refusal with both sets of figures (a pinned kind is refused without a gate).

Nothing is promoted before step 4 passes, and sessions load only promoted versions, so a job
killed anywhere leaves the current policy in place; the registered-but-unpromoted version of a
job killed during its gate stays in the index, unused. The server's end of the stdin pipe
closing (the server died) makes this process stop its command and exit at once.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import uuid
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any

from server.settings import RetrainSettings, TandemSettings
from storage.db import Database
from storage.errors import NotFoundError, StorageError
from storage.objectstore import ObjectStore

TOO_SMALL = 2
"""The retraining command's exit status for a dataset too small to train on."""
ROBOT = "xarm7_ability"
_LOG_LINES = 200


class JobFailed(Exception):
    """Why the job ends failed (the message is the job's ``error``)."""

    status = "failed"


class JobCancelled(JobFailed):
    """The job's cancel was requested while it ran (the message says when)."""

    status = "cancelled"


class JobLog:
    """The job's log tail and progress, written to its row (throttled by the caller)."""

    def __init__(self, database: Database, job_id: uuid.UUID) -> None:
        self.database = database
        self.job_id = job_id
        self.lines: deque[str] = deque(maxlen=_LOG_LINES)
        self._lock = threading.Lock()

    def line(self, text: str) -> None:
        with self._lock:
            self.lines.append(text.rstrip("\n"))

    def tail(self) -> str:
        with self._lock:
            return "\n".join(self.lines)

    def progress(self, done: int, total: int, text: str, **fields: Any) -> None:
        from storage.db.retrain_jobs import report_progress

        self.line(f"progress {done}/{total} {text}")
        with self.database.transaction() as tx:
            report_progress(tx, self.job_id, done=done, total=total, text=text,
                            log_tail=self.tail(), **fields)


def _watch_parent(on_gone: Callable[[], None]) -> None:
    """Call `on_gone` when the server's end of our stdin closes."""
    def wait() -> None:
        # The descriptor, not `sys.stdin.buffer`: a daemon thread blocked in a buffered read
        # holds that reader's lock, and the interpreter, closing stdin as it exits, aborts on it
        # (SIGABRT, "Fatal Python error: _enter_buffered_busy") after every job.
        try:
            while os.read(sys.stdin.fileno(), 1):
                pass
        except (OSError, ValueError):
            pass
        on_gone()

    threading.Thread(target=wait, name="parent-watch", daemon=True).start()


def run_command(argv: list[str], log: JobLog, stop: threading.Event) -> dict[str, Any]:
    """Run the retraining command; its final JSON object. Raises `JobFailed`."""
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True, bufsize=1,
                             start_new_session=True)
    stderr: deque[str] = deque(maxlen=50)

    def read_stderr() -> None:
        assert child.stderr is not None
        for line in child.stderr:
            stderr.append(line.rstrip("\n"))
            log.line(f"stderr: {line}")

    def stop_child() -> None:
        stop.wait()
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)

    threading.Thread(target=read_stderr, daemon=True).start()
    threading.Thread(target=stop_child, daemon=True).start()
    last = ""
    assert child.stdout is not None
    for line in child.stdout:
        text = line.rstrip("\n")
        if not text:
            continue
        last = text
        head, _, rest = text.partition(" ")
        if head == "progress":
            count, _, what = rest.partition(" ")
            done, _, total = count.partition("/")
            if done.isdigit() and total.isdigit():
                log.progress(int(done), int(total), f"retrain: {what}")
                continue
        log.line(text)
    code = child.wait()
    if stop.is_set():
        raise JobFailed("stopped")
    if code == TOO_SMALL:
        raise JobFailed("dataset too small: " + (" ".join(stderr) or "the command said no more"))
    if code != 0:
        why = f"killed by signal {-code}" if code < 0 else f"exited with status {code}"
        raise JobFailed(f"the retraining command {why}: " + " | ".join(list(stderr)[-5:]))
    try:
        result = json.loads(last)
    except json.JSONDecodeError:
        raise JobFailed(f"the retraining command's last line is not its JSON result: "
                        f"{last[:200]!r}") from None
    if not isinstance(result, dict) or not result.get("policy_version_id"):
        raise JobFailed(f"the retraining command's result names no policy_version_id: "
                        f"{last[:200]!r}")
    return result


def _freeze(database: Database, store: ObjectStore, task: str, retrain: RetrainSettings,
            log: JobLog) -> tuple[str, str]:
    """(dataset id, content hash) of the version frozen now."""
    from storage.dataset_versions import DatasetSpec, freeze_dataset
    from storage.db import dataset_episode_ids
    from storage.db.models import EpisodeRow

    log.progress(0, 1, "freezing the dataset")
    frozen = freeze_dataset(database, store, DatasetSpec(task=task, robot=ROBOT),
                            progress=log.line)
    dataset = frozen.dataset
    gate = set(retrain.gate_seeds)
    with database.read() as tx:
        ids = list(dataset_episode_ids(tx, dataset.id))
        seeds = {row.seed for row in tx.query(EpisodeRow).filter(EpisodeRow.id.in_(ids))} \
            if ids else set()
    clash = sorted(s for s in seeds if s in gate)
    if clash:
        raise JobFailed(f"dataset {dataset.id} holds episodes recorded on gate seeds "
                        f"{clash[:10]}: the gate would judge on data it trained on; record on "
                        "other seeds or change TANDEM_RETRAIN__GATE_SEEDS")
    log.progress(1, 1, f"froze dataset {dataset.name} ({len(ids)} episodes)",
                 dataset_id=dataset.id)
    return str(dataset.id), str(getattr(dataset, "content_hash", "") or "")


def _candidate_file(database: Database, store: ObjectStore, kind: str, version_id: str,
                    directory: Path) -> tuple[str, Path]:
    """(label, local file) of the registered version; refuses one of another kind or whose
    checkpoint is not in the store whole (it was never loadable: never promote it)."""
    from policies.errors import CheckpointError
    from policies.task.checkpoint import load_task_policy
    from storage.db.policies import get_policy_version

    with database.read() as tx:
        version = get_policy_version(tx, version_id)
        label, key, version_kind = version.label, version.checkpoint_key, version.kind
    if version_kind != kind:
        raise JobFailed(f"the command registered {label}, not a {kind} version")
    path = directory / "candidate.pt"
    try:
        store.get_file(key, path)
        load_task_policy(path, kind.removeprefix("task_"), ROBOT)
    except (StorageError, CheckpointError) as exc:
        raise JobFailed(f"{label}'s checkpoint ({key}) is not loadable: {exc}") from exc
    return label, path


def _judge(database: Database, store: ObjectStore, settings: TandemSettings,
           job_id: uuid.UUID, task: str, config: dict[str, Any], label: str, path: Path,
           version_id: str, log: JobLog) -> tuple[dict[str, Any], bool]:
    """Gate the candidate at `path` and promote it or record its refusal: (the gate's part of
    the job's result, whether it was promoted)."""
    from server.policies.resolver import GRASP, PolicyResolver
    from server.retraining.gate import run_gate
    from server.worker.autonomy.loading import task_kind
    from storage.db import PolicyRelease
    from storage.db.releases import get_release, promote_version, record_refusal
    from storage.db.retrain_jobs import get_job

    kind, retrain = task_kind(task), settings.retrain
    with database.read() as tx:
        current = tx.get(PolicyRelease, kind)
        pinned = bool(current is not None and current.pinned)
    if pinned:  # a person chose what runs: no gate, the candidate is recorded refused
        with database.transaction() as tx:
            record_refusal(tx, kind, version_id, actor="gate", job_id=job_id,
                           reason=f"{kind} is pinned: not gated, not promoted")
        return {"skipped": "pinned"}, False
    resolver = PolicyResolver(database, store, settings.data_dir / "policy_cache")
    incumbent = resolver.resolve(kind, "autonomy", robot=ROBOT)
    assert incumbent is not None  # required: the shipped file at least, or PolicyUnavailable
    seeds = config.get("gate_seeds") or retrain.gate_seeds
    # What sessions would run the winner with: the promoted grasp policy, if any, takes the
    # task policy's grasps (none: the gate runs without, as such a session would).
    grasp = (resolver.resolve(GRASP, "autonomy", required=False, robot=ROBOT)
             if bool(config.get("gate_grasp_handoff", retrain.gate_grasp_handoff)) else None)
    done = [0]

    def progress(text: str) -> None:
        done[0] += 1
        log.progress(done[0], 2 * len(seeds), f"gate: {text}")

    decision = run_gate(path, label, incumbent.path, incumbent.label, task=task, robot=ROBOT,
                        seeds=seeds, margin=float(config.get("gate_margin",
                                                             retrain.gate_margin)),
                        max_steps=int(config.get("gate_max_steps", retrain.gate_max_steps)),
                        grasp_path=grasp.path if grasp is not None else None,
                        grasp_label=grasp.label if grasp is not None else None,
                        progress=progress)
    with database.transaction() as tx:
        release = get_release(tx, kind, for_update=True)
        mine = get_job(tx, job_id, for_update=True)
        if mine.cancel_requested:  # a cancel while the gate ran: no promotion
            raise JobCancelled("cancelled during the gate; nothing promoted")
        if mine.status != "running":  # failed by a server that thought ours gone
            raise JobFailed(f"the job was {mine.status} before its gate finished; nothing "
                            "promoted")
        promote = decision.promote and not release.pinned
        if promote:
            promote_version(tx, kind, version_id, actor="gate", job_id=job_id,
                            reason=decision.reason, figures=decision.figures)
        else:
            record_refusal(tx, kind, version_id, actor="gate", job_id=job_id,
                           reason=(f"{kind} was pinned during the gate" if release.pinned
                                   else decision.reason), figures=decision.figures)
    return {**decision.figures, "reason": decision.reason}, promote


def run_job(job_id: uuid.UUID, settings: TandemSettings, stop: threading.Event) -> None:
    """Run the claimed job `job_id` to its end, writing its outcome to its row."""
    from server.worker.autonomy.loading import task_kind
    from storage.db.retrain_jobs import finish_job, get_job
    from storage.objectstore import open_object_store

    assert settings.database_url is not None and settings.object_store_url is not None
    database = Database.open(settings.database_url)
    store = open_object_store(settings.object_store_url)
    log = JobLog(database, job_id)
    try:
        with database.read() as tx:
            job = get_job(tx, job_id)
            task, config = job.task, dict(job.config)
        dataset_id, dataset_hash = _freeze(database, store, task, settings.retrain, log)
        argv = [part.replace("{python}", sys.executable) for part in settings.retrain.command]
        argv += ["--task", task, "--dataset", dataset_id,
                 *[str(a) for a in config.get("retrain_args", [])]]
        log.line("$ " + " ".join(argv))
        result = run_command(argv, log, stop)
        version_id = str(result["policy_version_id"])
        with tempfile.TemporaryDirectory(prefix="tandem-gate-") as tmp:
            label, path = _candidate_file(database, store, task_kind(task), version_id,
                                          Path(tmp))
            log.progress(0, 1, f"gate: {label}", policy_version_id=uuid.UUID(version_id))
            gate, promoted = _judge(database, store, settings, job_id, task, config, label,
                                    path, version_id, log)
        outcome = {"dataset_id": dataset_id,
                   "dataset_hash": result.get("dataset_hash") or dataset_hash,
                   "policy_version_id": version_id, "label": label,
                   "metrics": result.get("metrics", {}), "gate": gate, "promoted": promoted,
                   # what `--also` retrained beside it (registered, never promoted here: the
                   # gate judges the task policy only)
                   "companions": result.get("companions", {})}
        log.line(f"{label} {'promoted' if promoted else 'not promoted'}")
        with database.transaction() as tx:
            finish_job(tx, job_id, status="succeeded", result=outcome, promoted=promoted,
                       log_tail=log.tail())
    except JobFailed as exc:
        if not stop.is_set():
            log.line(f"{exc.status}: {exc}")
            with database.transaction() as tx:
                finish_job(tx, job_id, status=exc.status, error=str(exc), log_tail=log.tail(),
                           promoted=False)
    except Exception as exc:  # anything else: the job says why, the policy stays
        log.line(f"failed: {type(exc).__name__}: {exc}")
        with database.transaction() as tx:
            finish_job(tx, job_id, status="failed", promoted=False, log_tail=log.tail(),
                       error=f"{type(exc).__name__}: {exc}")
        raise
    finally:
        database.close()


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m server.retraining.job <job id>", file=sys.stderr)
        return 2
    stop = threading.Event()

    def gone() -> None:
        stop.set()
        # the command (its own session) is killed by run_command's watcher; give it a moment
        threading.Timer(2.0, lambda: os._exit(3)).start()

    _watch_parent(gone)
    signal.signal(signal.SIGTERM, lambda *_: gone())
    try:
        run_job(uuid.UUID(args[0]), TandemSettings(), stop)
    except NotFoundError as exc:  # e.g. a wrong job id (by hand): said in one line, no trace
        print(f"python -m server.retraining.job: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
