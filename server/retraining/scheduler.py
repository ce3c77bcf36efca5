"""The retraining scheduler of one server: triggers, claims, job processes, heartbeats.

A thread of `tandem serve` (never the event loop; never the training itself). Every
`RetrainSettings.poll_s` it:

1. fails the running jobs whose server is gone (a dead process on this host at once, another
   host's after `stale_after_s` without a heartbeat), so a job of a killed server is marked
   failed, with why, when any server (it, restarted, or another) next looks;
2. evaluates each enabled schedule's triggers (K corrective episodes since the task's last job;
   the cron expression's latest slot not yet fired) and queues a job; every server does this,
   and the database lets one of them queue (`storage.db.retrain_jobs`);
3. claims the oldest queued job when it runs none (unless `RetrainSettings.run_jobs` is off:
   then trainer hosts running `tandem retraining worker`, this loop alone, claim them), and
   starts its process
   (``python -m server.retraining.job <id>``, a session of its own, the server's settings in its
   environment, a pipe on its stdin whose closing tells it the server died);
4. stamps its jobs' heartbeats, stops those whose cancel was requested, and marks failed (or
   cancelled) a job whose process ended without finishing it (``kill -9`` of the process).

Requests over REST queue a job the same way (`request_job`); the next tick of whichever server
claims it runs it.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timedelta
from pathlib import Path
from typing import IO, Any

from server.retraining.cron import CronExpression
from server.settings import TandemSettings
from storage.db import Database, RetrainJob
from storage.db.retrain_jobs import (
    advance_cron,
    claim_next_job,
    count_corrective_episodes,
    fail_orphaned_jobs,
    finish_job,
    get_active_job,
    get_job,
    get_schedule,
    heartbeat,
    last_job,
    list_schedules,
    queue_job,
    set_job_process,
)
from storage.db.types import utc_now
from storage.db.vocabulary import RetrainTrigger, TrainingRunStatus
from storage.errors import ConflictError

log = logging.getLogger(__name__)
KILL_GRACE_S = 10.0
"""A cancelled job's process gets this long after SIGTERM before SIGKILL."""
REPO_ROOT = Path(__file__).resolve().parents[2]


def claimant_alive(claimant: str) -> bool | None:
    """Whether the server ``host:pid`` is alive; None when it is on another host."""
    host, _, pid = claimant.rpartition(":")
    if host != socket.gethostname() or not pid.isdigit():
        return None
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def evaluate_triggers(database: Database, now: datetime | None = None) -> list[RetrainJob]:
    """Queue a job for each enabled schedule whose trigger fired; the jobs queued here."""
    moment = now or utc_now()
    queued: list[RetrainJob] = []
    with database.read() as tx:
        tasks = [s.task for s in list_schedules(tx, enabled_only=True)]
    for task in tasks:
        with database.transaction() as tx:
            schedule = get_schedule(tx, task, for_update=True)
            if not schedule.enabled:
                continue
            trigger: RetrainTrigger | None = None
            if schedule.cron:
                slot = CronExpression.parse(schedule.cron).latest_slot(
                    moment, after=schedule.cron_fired_at or schedule.updated_at)
                # A slot is spent even while a job runs: it is skipped, not queued behind.
                if slot is not None and advance_cron(tx, schedule.id, slot):
                    trigger = RetrainTrigger.CRON
            if trigger is None and schedule.corrective_episodes:
                previous = last_job(tx, task)
                since = None if previous is None else previous.created_at
                if count_corrective_episodes(tx, task, since=since) >= \
                        schedule.corrective_episodes:
                    trigger = RetrainTrigger.CORRECTIVE_EPISODES
            if trigger is None or get_active_job(tx, task) is not None:
                continue
            try:
                queued.append(queue_job(tx, task, trigger=trigger, schedule_id=schedule.id,
                                        requested_by="schedule", config=schedule.config))
            except ConflictError:
                continue  # another server queued it first
    return queued


def request_job(database: Database, task: str, *, requested_by: str,
                config: dict[str, Any] | None = None) -> RetrainJob:
    """Queue a job on request (REST, CLI); `ConflictError` if the task has one queued or
    running. Without `config`, the task's schedule's (if any)."""
    with database.transaction() as tx:
        if config is None:
            try:
                config = dict(get_schedule(tx, task).config)
            except Exception:  # no schedule: defaults
                config = {}
        return queue_job(tx, task, trigger=RetrainTrigger.REQUEST, requested_by=requested_by,
                         config=config)


@dataclass
class _Child:
    job_id: uuid.UUID
    process: subprocess.Popen[bytes]
    log_file: IO[bytes]
    terminated_at: float | None = None


class RetrainScheduler:
    """One server's scheduler thread (`start` / `stop`); `tick` is one pass, for tests too."""

    def __init__(self, settings: TandemSettings, database: Database) -> None:
        self.settings = settings
        self.database = database
        self.claimant = f"{socket.gethostname()}:{os.getpid()}"
        self.children: dict[uuid.UUID, _Child] = {}
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ------------------------------------------------------------------ lifecycle

    def start(self) -> None:
        self._thread = threading.Thread(target=self._run, name="retrain-scheduler", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread; jobs still running here are killed and marked failed (a server
        that stops does not leave a job behind that nobody watches)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=30)
        for child in list(self.children.values()):
            self._kill(child, signal.SIGKILL)
            child.process.wait(timeout=10)
            self._settle(child, "the server stopped while the job ran")

    def run_forever(self) -> None:
        """The scheduler in the foreground (`tandem retraining worker`) until `request_stop`."""
        self._run()

    def request_stop(self) -> None:
        """End `run_forever` after its current tick (safe from a signal handler)."""
        self._stop.set()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self.tick()
            except Exception:  # a bad tick (database away) must not end the scheduler
                log.exception("retraining scheduler: tick failed")
            self._stop.wait(self.settings.retrain.poll_s)

    # ------------------------------------------------------------------ one pass

    def tick(self, now: datetime | None = None) -> None:
        moment = now or utc_now()
        stale = moment - timedelta(seconds=self.settings.retrain.stale_after_s)
        with self.database.transaction() as tx:
            for job in fail_orphaned_jobs(tx, claimant_alive=self._alive, stale_before=stale):
                log.warning("retraining job %s failed: %s", job.id, job.error)
        evaluate_triggers(self.database, moment)
        self._watch()
        if not self.children and self.settings.retrain.run_jobs:
            with self.database.transaction() as tx:
                claimed = claim_next_job(tx, self.claimant)
                job_id = None if claimed is None else claimed.id
            if job_id is not None:
                self._spawn(job_id)

    def _alive(self, claimant: str) -> bool | None:
        if claimant == self.claimant:
            return True
        return claimant_alive(claimant)

    def _environment(self) -> dict[str, str]:
        env = {k: v for k, v in os.environ.items() if not k.startswith("TANDEM_RETRAIN")}
        settings = self.settings
        assert settings.database_url is not None and settings.object_store_url is not None
        env.update({"TANDEM_DATABASE_URL": settings.database_url,
                    "TANDEM_OBJECT_STORE_URL": settings.object_store_url,
                    "TANDEM_DATA_DIR": str(settings.data_dir),
                    "TANDEM_RETRAIN": json.dumps(settings.retrain.model_dump(mode="json")),
                    "PYTHONPATH": os.pathsep.join(
                        p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH")) if p)})
        return env

    def _spawn(self, job_id: uuid.UUID) -> None:
        logs = self.settings.data_dir / "retrain_jobs"
        logs.mkdir(parents=True, exist_ok=True)
        log_file = open(logs / f"{job_id}.log", "ab")  # noqa: SIM115 (kept with the child)
        try:
            process = subprocess.Popen(
                [sys.executable, "-m", "server.retraining.job", str(job_id)],
                stdin=subprocess.PIPE, stdout=log_file, stderr=subprocess.STDOUT,
                env=self._environment(), cwd=REPO_ROOT, start_new_session=True)
        except OSError as exc:
            log_file.close()
            with self.database.transaction() as tx:
                finish_job(tx, job_id, status=TrainingRunStatus.FAILED, promoted=False,
                           error=f"could not start the job process: {exc}")
            return
        self.children[job_id] = _Child(job_id, process, log_file)
        with self.database.transaction() as tx:
            set_job_process(tx, job_id, process.pid)
        log.info("retraining job %s: process %d started", job_id, process.pid)

    def _watch(self) -> None:
        with self.database.transaction() as tx:
            cancel = set(heartbeat(tx, self.claimant))
        for child in list(self.children.values()):
            code = child.process.poll()
            if code is None:
                if child.job_id in cancel and child.terminated_at is None:
                    child.terminated_at = time.monotonic()
                    self._kill(child, signal.SIGTERM)
                elif child.terminated_at is not None and \
                        time.monotonic() - child.terminated_at > KILL_GRACE_S:
                    self._kill(child, signal.SIGKILL)
                continue
            why = (f"the job process was killed by signal {-code}" if code < 0
                   else f"the job process exited with status {code}")
            self._settle(child, why)

    def _kill(self, child: _Child, sig: signal.Signals) -> None:
        try:
            os.killpg(child.process.pid, sig)
        except ProcessLookupError:
            pass

    def _settle(self, child: _Child, why: str) -> None:
        """The child is gone: a job it left running is cancelled (if asked) or failed."""
        self.children.pop(child.job_id, None)
        child.log_file.close()
        if child.process.stdin is not None:
            try:
                child.process.stdin.close()
            except OSError:
                pass
        with self.database.transaction() as tx:
            job = get_job(tx, child.job_id)
            if job.status != TrainingRunStatus.RUNNING:
                return
            if job.cancel_requested:
                finish_job(tx, job.id, status=TrainingRunStatus.CANCELLED, promoted=False,
                           error="cancelled while running; the promoted policy is unchanged")
            else:
                finish_job(tx, job.id, status=TrainingRunStatus.FAILED, promoted=False,
                           error=f"{why} before the job finished; the promoted policy is "
                                 "unchanged")
