"""datasets as versions: content hash, task and robot, sizes, step counts by source, manifest

Revision ID: 0010
Revises: 0009
Create Date: 2027-02-21 12:00:00

A dataset frozen for retraining (`storage.dataset_versions`) is a version of the training data:
`content_hash` (SHA-256 over its manifest: which steps of which recordings, with each
recording's digest; unique, so a second freeze of the same data finds the first), the `task`
and `robot` it trains, `episode_count` and `step_count`, `steps_by_source` (the included steps
per control source, plus the pre-intervention steps) and `manifest` (per episode: recording
key and digest, the step ranges included and why). All nullable: datasets built before this
revision (`create_dataset`) hold a plain membership and none of these.

The downgrade drops the columns; the datasets and their membership stay.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0010"
down_revision: str | None = "0009"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _json() -> sa.types.TypeEngine:
    return sa.JSON().with_variant(postgresql.JSONB(), "postgresql")


def upgrade() -> None:
    with op.batch_alter_table("datasets") as batch:
        batch.add_column(sa.Column("content_hash", sa.String(64), nullable=True))
        batch.add_column(sa.Column("task", sa.String(128), nullable=True))
        batch.add_column(sa.Column("robot", sa.String(128), nullable=True))
        batch.add_column(sa.Column("episode_count", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("step_count", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("steps_by_source", _json(), nullable=True))
        batch.add_column(sa.Column("manifest", _json(), nullable=True))
        batch.create_index(batch.f("ix_datasets_content_hash"), ["content_hash"], unique=True)
        batch.create_index(batch.f("ix_datasets_task"), ["task"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("datasets") as batch:
        batch.drop_index(batch.f("ix_datasets_task"))
        batch.drop_index(batch.f("ix_datasets_content_hash"))
        for column in ("manifest", "steps_by_source", "step_count", "episode_count", "robot",
                       "task", "content_hash"):
            batch.drop_column(column)
