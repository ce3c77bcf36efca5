"""The tables of gated promotion and scheduled retraining (migration 0007).

- ``policy_releases``: per policy kind, the version new episodes run (``promoted_version_id``;
  NULL: the shipped checkpoint) and whether a person pinned it (the gate then promotes nothing).
- ``policy_release_events``: the history of each kind's promoted version: every promotion,
  refusal (a regression, with the candidate's and the incumbent's figures), pin, unpin and
  rollback, with who did it and why.
- ``retrain_schedules``: per task, when retraining runs by itself (K new corrective episodes,
  a cron expression) and the job's configuration (retrain arguments, gate).
- ``retrain_jobs``: one retraining (freeze, retrain, gate, promote), claimed by one server,
  run in a process of its own, with its progress, log tail and outcome.

They live in a module of their own, beside ``models.py``, so that the other tables' module is
left alone; repositories: `storage.db.releases`, `storage.db.retrain_jobs`.
"""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import Boolean, ForeignKey, Index, Integer, String, Text, text
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base, string_enum
from storage.db.ids import new_id
from storage.db.types import utc_now
from storage.db.vocabulary import ReleaseAction, RetrainTrigger, TrainingRunStatus

ACTIVE_JOB_STATUSES = ("queued", "running")
"""A task has at most one job in these (a partial unique index): two servers that both see
a trigger fire cannot both queue it."""


class PolicyRelease(Base):
    """Which version of one policy kind new episodes run, and whether it is pinned."""

    __tablename__ = "policy_releases"

    kind: Mapped[str] = mapped_column(String(64), primary_key=True)
    promoted_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL"))
    pinned: Mapped[bool] = mapped_column(Boolean, default=False)
    updated_at: Mapped[datetime] = mapped_column(default=utc_now)


class PolicyReleaseEvent(Base):
    """One change (or refused change) of a kind's promoted version."""

    __tablename__ = "policy_release_events"

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    kind: Mapped[str] = mapped_column(String(64), index=True)
    action: Mapped[ReleaseAction] = mapped_column(
        string_enum(ReleaseAction, "release_action"))
    version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL"))
    """The version promoted, refused, pinned or rolled back to (NULL: the shipped one)."""
    previous_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL"))
    """The version promoted before (NULL: the shipped one)."""
    actor: Mapped[str | None] = mapped_column(String(128))
    reason: Mapped[str | None] = mapped_column(Text)
    figures: Mapped[dict[str, Any]] = mapped_column(default=dict)
    """The gate's comparison: candidate and incumbent per-seed outcomes and rates, rule, margin."""
    job_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("retrain_jobs.id", ondelete="SET NULL"))
    created_at: Mapped[datetime] = mapped_column(default=utc_now, index=True)


class RetrainSchedule(Base):
    """When one task's policy retrains by itself."""

    __tablename__ = "retrain_schedules"

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    task: Mapped[str] = mapped_column(String(128), unique=True)
    enabled: Mapped[bool] = mapped_column(Boolean, default=True)
    corrective_episodes: Mapped[int | None] = mapped_column(Integer)
    """K: queue a job once K corrective episodes finished since the task's last job."""
    cron: Mapped[str | None] = mapped_column(String(128))
    """A 5-field cron expression (UTC)."""
    cron_fired_at: Mapped[datetime | None]
    """The last cron slot a job was queued for (a slot fires once, whichever server sees it)."""
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(default=utc_now)


class RetrainJob(Base):
    """One retraining of a task's policy: freeze a dataset, retrain, gate, promote."""

    __tablename__ = "retrain_jobs"
    __table_args__ = (
        Index("ix_retrain_jobs_one_active_per_task", "task", unique=True,
              sqlite_where=text("status IN ('queued', 'running')"),
              postgresql_where=text("status IN ('queued', 'running')")),
    )

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    task: Mapped[str] = mapped_column(String(128), index=True)
    schedule_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("retrain_schedules.id", ondelete="SET NULL"))
    trigger: Mapped[RetrainTrigger] = mapped_column(
        string_enum(RetrainTrigger, "retrain_trigger"))
    requested_by: Mapped[str | None] = mapped_column(String(128))
    status: Mapped[TrainingRunStatus] = mapped_column(
        string_enum(TrainingRunStatus, "retrain_job_status"),
        default=TrainingRunStatus.QUEUED, index=True)
    config: Mapped[dict[str, Any]] = mapped_column(default=dict)
    cancel_requested: Mapped[bool] = mapped_column(Boolean, default=False)
    claimed_by: Mapped[str | None] = mapped_column(String(256))
    """``host:pid`` of the server that runs it."""
    pid: Mapped[int | None] = mapped_column(Integer)
    """The job process's pid (on the claimant's host)."""
    heartbeat_at: Mapped[datetime | None]
    progress_done: Mapped[int] = mapped_column(Integer, default=0)
    progress_total: Mapped[int] = mapped_column(Integer, default=0)
    progress_text: Mapped[str | None] = mapped_column(String(512))
    log_tail: Mapped[str] = mapped_column(Text, default="")
    dataset_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("datasets.id", ondelete="SET NULL"))
    policy_version_id: Mapped[uuid.UUID | None] = mapped_column(
        ForeignKey("policy_versions.id", ondelete="SET NULL"))
    promoted: Mapped[bool | None] = mapped_column(Boolean)
    result: Mapped[dict[str, Any]] = mapped_column(default=dict)
    error: Mapped[str | None] = mapped_column(Text)
    created_at: Mapped[datetime] = mapped_column(default=utc_now, index=True)
    started_at: Mapped[datetime | None]
    ended_at: Mapped[datetime | None]
