"""episode review (tags, notes, failure reasons, step spans), quality flags, listing indexes

Revision ID: 0008
Revises: 0007
Create Date: 2027-02-20 12:00:00

Reviewers (admins and trainers) tag episodes: `episode_tags` holds free tags and the reserved
`exclude` (an excluded episode never enters a dataset by default), `episode_reviews` an
episode's note and the reviewer's failure reason, `episode_spans` marked step ranges. The
server computes quality flags when an episode's recording closes: `episode_quality` holds the
statistics and thresholds of that computation, `episode_quality_flags` one row per flag raised
(motionless, jerky, input_gap, loop_overrun), indexed for filtering.

The listings filter and sort on more than the first schema indexed: `episodes.mode`,
`episodes.ended_at`, `sessions.mode`, and segments by (episode, source) for the control-source
filters and statistics get indexes.

The downgrade drops the review and quality tables (their contents are lost) and the indexes.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0008"
down_revision: str | None = "0007"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

INDEXES = (
    ("episodes", "ix_episodes_mode", ["mode"]),
    ("episodes", "ix_episodes_ended_at", ["ended_at"]),
    ("sessions", "ix_sessions_mode", ["mode"]),
    ("control_segments", "ix_control_segments_episode_id_source", ["episode_id", "source"]),
)


def _episode_fk(table: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint(["episode_id"], ["episodes.id"],
                                   name=op.f(f"fk_{table}_episode_id_episodes"),
                                   ondelete="CASCADE")


def upgrade() -> None:
    op.create_table(
        "episode_tags",
        sa.Column("episode_id", sa.Uuid(), nullable=False),
        sa.Column("tag", sa.String(length=64), nullable=False),
        sa.Column("created_by", sa.String(length=128), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        _episode_fk("episode_tags"),
        sa.PrimaryKeyConstraint("episode_id", "tag", name=op.f("pk_episode_tags")),
    )
    with op.batch_alter_table("episode_tags", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_episode_tags_tag"), ["tag"], unique=False)

    op.create_table(
        "episode_reviews",
        sa.Column("episode_id", sa.Uuid(), nullable=False),
        sa.Column("note", sa.Text(), nullable=True),
        sa.Column("failure_reason", sa.String(length=128), nullable=True),
        sa.Column("updated_by", sa.String(length=128), nullable=True),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        _episode_fk("episode_reviews"),
        sa.PrimaryKeyConstraint("episode_id", name=op.f("pk_episode_reviews")),
    )
    with op.batch_alter_table("episode_reviews", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_episode_reviews_failure_reason"),
                              ["failure_reason"], unique=False)

    op.create_table(
        "episode_spans",
        sa.Column("id", sa.Uuid(), nullable=False),
        sa.Column("episode_id", sa.Uuid(), nullable=False),
        sa.Column("start_step", sa.Integer(), nullable=False),
        sa.Column("end_step", sa.Integer(), nullable=False),
        sa.Column("label", sa.String(length=64), nullable=False),
        sa.Column("note", sa.Text(), nullable=True),
        sa.Column("created_by", sa.String(length=128), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("start_step >= 0",
                           name=op.f("ck_episode_spans_span_start_non_negative")),
        sa.CheckConstraint("end_step > start_step",
                           name=op.f("ck_episode_spans_span_not_empty")),
        _episode_fk("episode_spans"),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_episode_spans")),
    )
    with op.batch_alter_table("episode_spans", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_episode_spans_episode_id"), ["episode_id"],
                              unique=False)

    op.create_table(
        "episode_quality",
        sa.Column("episode_id", sa.Uuid(), nullable=False),
        sa.Column("stats", sa.JSON().with_variant(postgresql.JSONB(), "postgresql"),
                  nullable=False),
        sa.Column("thresholds", sa.JSON().with_variant(postgresql.JSONB(),
                                                       "postgresql"), nullable=False),
        sa.Column("computed_at", sa.DateTime(timezone=True), nullable=False),
        _episode_fk("episode_quality"),
        sa.PrimaryKeyConstraint("episode_id", name=op.f("pk_episode_quality")),
    )
    op.create_table(
        "episode_quality_flags",
        sa.Column("episode_id", sa.Uuid(), nullable=False),
        sa.Column("flag", sa.String(length=32), nullable=False),
        sa.Column("occurrences", sa.Integer(), nullable=False),
        sa.Column("steps", sa.Integer(), nullable=False),
        sa.Column("first_step", sa.Integer(), nullable=False),
        sa.Column("worst", sa.Float(), nullable=False),
        _episode_fk("episode_quality_flags"),
        sa.PrimaryKeyConstraint("episode_id", "flag", name=op.f("pk_episode_quality_flags")),
    )
    with op.batch_alter_table("episode_quality_flags", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_episode_quality_flags_flag"), ["flag"],
                              unique=False)

    for table, name, columns in INDEXES:
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.create_index(name, columns, unique=False)


def downgrade() -> None:
    for table, name, _ in reversed(INDEXES):
        with op.batch_alter_table(table, schema=None) as batch_op:
            batch_op.drop_index(name)
    for table, index in (("episode_quality_flags", "ix_episode_quality_flags_flag"),
                         ("episode_quality", None),
                         ("episode_spans", "ix_episode_spans_episode_id"),
                         ("episode_reviews", "ix_episode_reviews_failure_reason"),
                         ("episode_tags", "ix_episode_tags_tag")):
        if index is not None:
            with op.batch_alter_table(table, schema=None) as batch_op:
                batch_op.drop_index(index)
        op.drop_table(table)
