"""promoted policy versions per kind with their history; retraining schedules and jobs

Revision ID: 0007
Revises: 0006
Create Date: 2027-02-20 12:00:00

`policy_releases` says which version of a kind new episodes run (NULL: the shipped checkpoint)
and whether it is pinned; `policy_release_events` is its history (promoted, refused with both
sets of figures, pinned, unpinned, rolled back). `retrain_schedules` holds when a task retrains
by itself (K corrective episodes, a cron expression), `retrain_jobs` each retraining with its
claimant, progress, log tail and outcome; a partial unique index allows one queued or running
job per task, so two servers that see the same trigger cannot both queue it.

The value lists are written out: a revision is frozen history and must not follow the enums.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0007"
down_revision: str | None = "0006"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

ACTIONS = ("promoted", "refused", "pinned", "unpinned", "rolled_back")
TRIGGERS = ("corrective_episodes", "cron", "request")
JOB_STATUSES = ("queued", "running", "succeeded", "failed", "cancelled")
JSON = sa.JSON().with_variant(postgresql.JSONB(), "postgresql")
ACTIVE = sa.text("status IN ('queued', 'running')")


def _enum(values: Sequence[str], name: str) -> sa.Enum:
    return sa.Enum(*values, name=name, native_enum=False, create_constraint=True, length=32)


def _time(name: str, nullable: bool = False) -> sa.Column:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def _fk(table: str, column: str, target: str, ondelete: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint([column], [f"{target}.id"],
                                   name=op.f(f"fk_{table}_{column}_{target}"), ondelete=ondelete)


def upgrade() -> None:
    op.create_table(
        "policy_releases",
        sa.Column("kind", sa.String(length=64), nullable=False),
        sa.Column("promoted_version_id", sa.Uuid(), nullable=True),
        sa.Column("pinned", sa.Boolean(), nullable=False),
        _time("updated_at"),
        _fk("policy_releases", "promoted_version_id", "policy_versions", "SET NULL"),
        sa.PrimaryKeyConstraint("kind", name=op.f("pk_policy_releases")),
    )
    op.create_table(
        "retrain_schedules",
        sa.Column("id", sa.Uuid(), nullable=False),
        sa.Column("task", sa.String(length=128), nullable=False),
        sa.Column("enabled", sa.Boolean(), nullable=False),
        sa.Column("corrective_episodes", sa.Integer(), nullable=True),
        sa.Column("cron", sa.String(length=128), nullable=True),
        _time("cron_fired_at", nullable=True),
        sa.Column("config", JSON, nullable=False),
        _time("created_at"),
        _time("updated_at"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_retrain_schedules")),
        sa.UniqueConstraint("task", name=op.f("uq_retrain_schedules_task")),
    )
    op.create_table(
        "retrain_jobs",
        sa.Column("id", sa.Uuid(), nullable=False),
        sa.Column("task", sa.String(length=128), nullable=False),
        sa.Column("schedule_id", sa.Uuid(), nullable=True),
        sa.Column("trigger", _enum(TRIGGERS, "retrain_trigger"), nullable=False),
        sa.Column("requested_by", sa.String(length=128), nullable=True),
        sa.Column("status", _enum(JOB_STATUSES, "retrain_job_status"), nullable=False),
        sa.Column("config", JSON, nullable=False),
        sa.Column("cancel_requested", sa.Boolean(), nullable=False),
        sa.Column("claimed_by", sa.String(length=256), nullable=True),
        sa.Column("pid", sa.Integer(), nullable=True),
        _time("heartbeat_at", nullable=True),
        sa.Column("progress_done", sa.Integer(), nullable=False),
        sa.Column("progress_total", sa.Integer(), nullable=False),
        sa.Column("progress_text", sa.String(length=512), nullable=True),
        sa.Column("log_tail", sa.Text(), nullable=False),
        sa.Column("dataset_id", sa.Uuid(), nullable=True),
        sa.Column("policy_version_id", sa.Uuid(), nullable=True),
        sa.Column("promoted", sa.Boolean(), nullable=True),
        sa.Column("result", JSON, nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        _time("created_at"),
        _time("started_at", nullable=True),
        _time("ended_at", nullable=True),
        _fk("retrain_jobs", "schedule_id", "retrain_schedules", "SET NULL"),
        _fk("retrain_jobs", "dataset_id", "datasets", "SET NULL"),
        _fk("retrain_jobs", "policy_version_id", "policy_versions", "SET NULL"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_retrain_jobs")),
    )
    with op.batch_alter_table("retrain_jobs", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_retrain_jobs_task"), ["task"], unique=False)
        batch_op.create_index(batch_op.f("ix_retrain_jobs_status"), ["status"], unique=False)
        batch_op.create_index(batch_op.f("ix_retrain_jobs_created_at"), ["created_at"],
                              unique=False)
        batch_op.create_index("ix_retrain_jobs_one_active_per_task", ["task"], unique=True,
                              sqlite_where=ACTIVE, postgresql_where=ACTIVE)
    op.create_table(
        "policy_release_events",
        sa.Column("id", sa.Uuid(), nullable=False),
        sa.Column("kind", sa.String(length=64), nullable=False),
        sa.Column("action", _enum(ACTIONS, "release_action"), nullable=False),
        sa.Column("version_id", sa.Uuid(), nullable=True),
        sa.Column("previous_version_id", sa.Uuid(), nullable=True),
        sa.Column("actor", sa.String(length=128), nullable=True),
        sa.Column("reason", sa.Text(), nullable=True),
        sa.Column("figures", JSON, nullable=False),
        sa.Column("job_id", sa.Uuid(), nullable=True),
        _time("created_at"),
        _fk("policy_release_events", "version_id", "policy_versions", "SET NULL"),
        _fk("policy_release_events", "previous_version_id", "policy_versions", "SET NULL"),
        _fk("policy_release_events", "job_id", "retrain_jobs", "SET NULL"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_policy_release_events")),
    )
    with op.batch_alter_table("policy_release_events", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_policy_release_events_kind"), ["kind"],
                              unique=False)
        batch_op.create_index(batch_op.f("ix_policy_release_events_created_at"),
                              ["created_at"], unique=False)


def downgrade() -> None:
    op.drop_table("policy_release_events")
    op.drop_table("retrain_jobs")
    op.drop_table("retrain_schedules")
    op.drop_table("policy_releases")
