"""Retraining schedules and jobs: queue once, claim once, report progress, finish once.

Once-only, when several servers share the database, rests on the database, never on a
server's memory:

- queueing: a partial unique index allows one ``queued`` or ``running`` job per task, so two
  servers that both see K episodes accumulate (or both request one) queue one job; the loser
  gets a `ConflictError`;
- a cron slot: ``cron_fired_at`` moves forward by a conditional UPDATE (``WHERE cron_fired_at
  < slot``), which exactly one transaction wins;
- claiming: ``SELECT ... FOR UPDATE SKIP LOCKED`` on PostgreSQL (a second server skips the row
  the first is claiming instead of waiting for it), then ``UPDATE ... WHERE status =
  'queued'``, which only one claimant can match (on SQLite the write lock of BEGIN IMMEDIATE
  already serialises claimants).

Finishing is conditional too (a job already finished stays as it finished), so a cancel, the
job's own end and a restart's sweep never overwrite one another.
"""

from __future__ import annotations

import uuid
from collections.abc import Callable
from datetime import datetime
from typing import Any

from sqlalchemy import exists, func, or_, select, update

from storage.db.database import Transaction
from storage.db.models import ControlSegment, EpisodeRow
from storage.db.release_models import ACTIVE_JOB_STATUSES, RetrainJob, RetrainSchedule
from storage.db.rows import as_uuid, fetch, insert, json_object
from storage.db.types import utc_now
from storage.db.vocabulary import (
    AUTONOMY_MODE,
    FINISHED_TRAINING_STATUSES,
    ControlSource,
    EpisodeStatus,
    RetrainTrigger,
    TrainingRunStatus,
    parse_enum,
    validate_name,
)
from storage.errors import InvalidValueError, NotFoundError

LOG_TAIL_CHARS = 8000
"""How much of a job's log its row keeps (the end of it)."""



# ---------------------------------------------------------------------------- schedules


def set_schedule(tx: Transaction, task: str, *, enabled: bool = True,
                 corrective_episodes: int | None = None, cron: str | None = None,
                 config: dict[str, Any] | None = None) -> RetrainSchedule:
    """Create or replace ``task``'s schedule. ``cron`` must have been checked by the caller
    (the parser lives with the scheduler); ``corrective_episodes`` is K >= 1 or None."""
    validate_name(task, "task")
    if corrective_episodes is not None and (isinstance(corrective_episodes, bool)
                                            or not isinstance(corrective_episodes, int)
                                            or corrective_episodes < 1):
        raise InvalidValueError(
            f"corrective_episodes must be a positive integer, got {corrective_episodes!r}")
    row = tx.scalars(select(RetrainSchedule).where(RetrainSchedule.task == task)
                     .with_for_update()).one_or_none()
    now = utc_now()
    if row is None:
        row = RetrainSchedule(task=task, created_at=now, cron_fired_at=None)
        tx.add(row)
    if cron != row.cron:
        row.cron_fired_at = None  # a new expression starts from now, not from the old slots
    row.enabled = bool(enabled)
    row.corrective_episodes = corrective_episodes
    row.cron = cron
    row.config = json_object(config, "config")
    row.updated_at = now
    tx.flush()
    return row


def get_schedule(tx: Transaction, task: str, *, for_update: bool = False) -> RetrainSchedule:
    query = select(RetrainSchedule).where(RetrainSchedule.task == task)
    row = tx.scalars(query.with_for_update() if for_update else query).one_or_none()
    if row is None:
        raise NotFoundError(f"no retraining schedule for task {task!r}")
    return row


def list_schedules(tx: Transaction, *, enabled_only: bool = False) -> list[RetrainSchedule]:
    query = select(RetrainSchedule).order_by(RetrainSchedule.task)
    if enabled_only:
        query = query.where(RetrainSchedule.enabled.is_(True))
    return list(tx.scalars(query))


def advance_cron(tx: Transaction, schedule_id: uuid.UUID, slot: datetime) -> bool:
    """Mark the cron ``slot`` fired; True for exactly one caller per slot."""
    result = tx.execute(
        update(RetrainSchedule)
        .where(RetrainSchedule.id == schedule_id,
               or_(RetrainSchedule.cron_fired_at.is_(None),
                   RetrainSchedule.cron_fired_at < slot))
        .values(cron_fired_at=slot)
        .execution_options(synchronize_session=False))
    return bool(getattr(result, "rowcount", 0) == 1)


def count_corrective_episodes(tx: Transaction, task: str, *,
                              since: datetime | None = None) -> int:
    """Finished autonomy episodes of ``task`` with at least one ``human:correction`` segment
    (ended after ``since``)."""
    corrected = exists().where(ControlSegment.episode_id == EpisodeRow.id,
                               ControlSegment.source == ControlSource.HUMAN_CORRECTION)
    query = select(func.count()).select_from(EpisodeRow).where(
        EpisodeRow.task == task, EpisodeRow.mode == AUTONOMY_MODE,
        EpisodeRow.status != EpisodeStatus.RUNNING, EpisodeRow.ended_at.is_not(None),
        corrected)
    if since is not None:
        query = query.where(EpisodeRow.ended_at > since)
    return int(tx.scalar(query) or 0)


# ---------------------------------------------------------------------------- jobs


def queue_job(tx: Transaction, task: str, *, trigger: RetrainTrigger | str,
              schedule_id: uuid.UUID | None = None, requested_by: str | None = None,
              config: dict[str, Any] | None = None) -> RetrainJob:
    """A ``queued`` job; `ConflictError` if ``task`` already has a queued or running one."""
    row = RetrainJob(task=validate_name(task, "task"),
                     trigger=parse_enum(RetrainTrigger, trigger, "trigger"),
                     schedule_id=schedule_id, requested_by=requested_by,
                     status=TrainingRunStatus.QUEUED, config=json_object(config, "config"),
                     cancel_requested=False, progress_done=0, progress_total=0, log_tail="",
                     result={}, created_at=utc_now())
    active = get_active_job(tx, task)
    what = f" ({active.id}, {active.status})" if active is not None else ""
    return insert(tx, row, f"task {task!r} already has a queued or running job{what}")


def get_job(tx: Transaction, job_id: uuid.UUID | str, *, for_update: bool = False
            ) -> RetrainJob:
    return fetch(tx, RetrainJob, job_id, for_update=for_update)


def get_active_job(tx: Transaction, task: str) -> RetrainJob | None:
    return tx.scalars(select(RetrainJob).where(
        RetrainJob.task == task, RetrainJob.status.in_(ACTIVE_JOB_STATUSES))).one_or_none()


def last_job(tx: Transaction, task: str) -> RetrainJob | None:
    """The task's newest job, whatever its status."""
    return tx.scalars(select(RetrainJob).where(RetrainJob.task == task)
                      .order_by(RetrainJob.created_at.desc(), RetrainJob.id.desc())
                      .limit(1)).one_or_none()


def list_jobs(tx: Transaction, *, task: str | None = None,
              status: TrainingRunStatus | str | None = None,
              limit: int | None = 100) -> list[RetrainJob]:
    """Jobs, newest first."""
    query = select(RetrainJob).order_by(RetrainJob.created_at.desc(), RetrainJob.id.desc())
    if task is not None:
        query = query.where(RetrainJob.task == task)
    if status is not None:
        query = query.where(RetrainJob.status == parse_enum(TrainingRunStatus, status,
                                                            "status"))
    if limit is not None:
        query = query.limit(limit)
    return list(tx.scalars(query))


def claim_next_job(tx: Transaction, claimant: str) -> RetrainJob | None:
    """The oldest queued job, now ``running`` and claimed by ``claimant``; None when there is
    none or another server claimed it first."""
    candidates = tx.scalars(
        select(RetrainJob.id).where(RetrainJob.status == TrainingRunStatus.QUEUED)
        .order_by(RetrainJob.created_at, RetrainJob.id).limit(1)
        .with_for_update(skip_locked=True)).all()
    for job_id in candidates:
        now = utc_now()
        result = tx.execute(
            update(RetrainJob)
            .where(RetrainJob.id == job_id, RetrainJob.status == TrainingRunStatus.QUEUED)
            .values(status=TrainingRunStatus.RUNNING, claimed_by=claimant, started_at=now,
                    heartbeat_at=now)
            .execution_options(synchronize_session=False))
        if getattr(result, "rowcount", 0) == 1:
            job = tx.get(RetrainJob, job_id, populate_existing=True)
            assert job is not None
            return job
    return None


def set_job_process(tx: Transaction, job_id: uuid.UUID | str, pid: int) -> None:
    tx.execute(update(RetrainJob).where(RetrainJob.id == as_uuid(job_id, "job id"))
               .values(pid=pid).execution_options(synchronize_session=False))


def heartbeat(tx: Transaction, claimant: str) -> list[uuid.UUID]:
    """Stamp the running jobs of ``claimant``; returns those whose cancel was requested."""
    tx.execute(update(RetrainJob)
               .where(RetrainJob.claimed_by == claimant,
                      RetrainJob.status == TrainingRunStatus.RUNNING)
               .values(heartbeat_at=utc_now()).execution_options(synchronize_session=False))
    return list(tx.scalars(select(RetrainJob.id).where(
        RetrainJob.claimed_by == claimant, RetrainJob.status == TrainingRunStatus.RUNNING,
        RetrainJob.cancel_requested.is_(True))))


def report_progress(tx: Transaction, job_id: uuid.UUID | str, *, done: int | None = None,
                    total: int | None = None, text: str | None = None,
                    log_tail: str | None = None, **fields: Any) -> None:
    """Update a running job's progress (and other columns: ``dataset_id``,
    ``policy_version_id``); a finished job is left alone."""
    values: dict[str, Any] = dict(fields)
    if done is not None:
        values["progress_done"] = int(done)
    if total is not None:
        values["progress_total"] = int(total)
    if text is not None:
        values["progress_text"] = text[:512]
    if log_tail is not None:
        values["log_tail"] = log_tail[-LOG_TAIL_CHARS:]
    if values:
        tx.execute(update(RetrainJob)
                   .where(RetrainJob.id == as_uuid(job_id, "job id"),
                          RetrainJob.status == TrainingRunStatus.RUNNING)
                   .values(**values).execution_options(synchronize_session=False))


def finish_job(tx: Transaction, job_id: uuid.UUID | str, *, status: TrainingRunStatus | str,
               error: str | None = None, result: dict[str, Any] | None = None,
               promoted: bool | None = None, log_tail: str | None = None) -> bool:
    """End a queued or running job; False (and no change) when it had already finished."""
    outcome = parse_enum(TrainingRunStatus, status, "job status")
    if outcome not in FINISHED_TRAINING_STATUSES:
        raise InvalidValueError(f"a job finishes as succeeded, failed or cancelled, not {outcome}")
    values: dict[str, Any] = {"status": outcome, "error": error, "ended_at": utc_now()}
    if result is not None:
        values["result"] = json_object(result, "result")
    if promoted is not None:
        values["promoted"] = promoted
    if log_tail is not None:
        values["log_tail"] = log_tail[-LOG_TAIL_CHARS:]
    done = tx.execute(update(RetrainJob)
                      .where(RetrainJob.id == as_uuid(job_id, "job id"),
                             RetrainJob.status.in_(ACTIVE_JOB_STATUSES))
                      .values(**values).execution_options(synchronize_session=False))
    return bool(getattr(done, "rowcount", 0) == 1)


def request_cancel(tx: Transaction, job_id: uuid.UUID | str) -> RetrainJob:
    """A queued job is cancelled at once; a running one is flagged, and the server running it
    stops its process at its next heartbeat. A finished job is returned as it is."""
    job = fetch(tx, RetrainJob, job_id, for_update=True)
    if job.status == TrainingRunStatus.QUEUED:
        finish_job(tx, job.id, status=TrainingRunStatus.CANCELLED, error="cancelled while queued")
    elif job.status == TrainingRunStatus.RUNNING:
        job.cancel_requested = True
        tx.flush()
    return _refreshed(tx, job.id)


def running_jobs(tx: Transaction) -> list[RetrainJob]:
    return list(tx.scalars(select(RetrainJob).where(
        RetrainJob.status == TrainingRunStatus.RUNNING)))


def fail_orphaned_jobs(tx: Transaction, *, claimant_alive: Callable[[str], bool | None],
                       stale_before: datetime) -> list[RetrainJob]:
    """Mark failed the running jobs whose server is gone: ``claimant_alive(claimed_by)`` is
    False (a server on this host whose process is dead: known at once), or the job has had no
    heartbeat since ``stale_before`` (a server on another host, or a process that reused a dead
    server's pid: a live server stamps its jobs every poll)."""
    now = utc_now()
    failed: list[RetrainJob] = []
    for job in running_jobs(tx):
        claimant = job.claimed_by or ""
        alive = claimant_alive(claimant)
        stale = job.heartbeat_at is None or job.heartbeat_at < stale_before
        if alive is not False and not stale:
            continue
        beat = job.heartbeat_at.isoformat() if job.heartbeat_at else "never"
        why = (f"the server that ran it ({claimant}) stopped while the job was running (last "
               f"heartbeat {beat}, found {now.isoformat()}); the promoted policy is unchanged")
        if finish_job(tx, job.id, status=TrainingRunStatus.FAILED, error=why, promoted=False):
            failed.append(_refreshed(tx, job.id))
    return failed


def _refreshed(tx: Transaction, job_id: uuid.UUID) -> RetrainJob:
    row = tx.get(RetrainJob, job_id, populate_existing=True)
    assert row is not None
    return row


__all__ = [
    "LOG_TAIL_CHARS",
    "advance_cron",
    "claim_next_job",
    "count_corrective_episodes",
    "fail_orphaned_jobs",
    "finish_job",
    "get_active_job",
    "get_job",
    "get_schedule",
    "heartbeat",
    "last_job",
    "list_jobs",
    "list_schedules",
    "queue_job",
    "report_progress",
    "request_cancel",
    "running_jobs",
    "set_job_process",
    "set_schedule",
]
