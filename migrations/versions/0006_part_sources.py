"""control segments name who drove the arm and who drove the hand; the hand policy's source

Revision ID: 0006
Revises: 0005
Create Date: 2027-02-10 12:00:00

A step has one overall control source (who holds the robot's authority) and, since the copilot
mode, a source per body part: the human moves the arm while the hand policy (`policy:hand`)
drives the hand. `control_segments` gains `arm_source` and `hand_source` (NOT NULL, the same
vocabulary), backfilled from `source`, which is what every older segment means: one source
drove the whole robot. `policy:hand` joins the values all three columns allow.

The downgrade drops the part columns (their detail is lost; `source` keeps the overall story)
and refuses to run while a segment's overall source is `policy:hand`, a word the older schema
cannot hold and that no other word would tell truthfully.

The value lists are written out: a revision is frozen history and must not follow the enums.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from alembic.util import CommandError

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_SOURCES = ("human", "policy:grasp", "policy:task", "human:correction", "hold")
NEW_SOURCES = (*OLD_SOURCES, "policy:hand")
PART_COLUMNS = {"arm_source": "arm_control_source", "hand_source": "hand_control_source"}


def _source_type(values: Sequence[str], name: str) -> sa.Enum:
    return sa.Enum(*values, name=name, native_enum=False, create_constraint=True, length=32)


def upgrade() -> None:
    # batch: SQLite cannot change a CHECK constraint in place (it rebuilds the table). The
    # part columns come in nullable, are filled, then get their CHECK and NOT NULL.
    with op.batch_alter_table("control_segments") as batch:
        batch.alter_column("source", existing_type=_source_type(OLD_SOURCES, "control_source"),
                           type_=sa.String(32), existing_nullable=False)
        for column in PART_COLUMNS:
            batch.add_column(sa.Column(column, sa.String(32), nullable=True))
    op.execute(sa.text("UPDATE control_segments SET arm_source = source, hand_source = source"))
    with op.batch_alter_table("control_segments") as batch:
        batch.alter_column("source", existing_type=sa.String(32),
                           type_=_source_type(NEW_SOURCES, "control_source"),
                           existing_nullable=False)
        for column, name in PART_COLUMNS.items():
            batch.alter_column(column, existing_type=sa.String(32),
                               type_=_source_type(NEW_SOURCES, name), nullable=False)


def downgrade() -> None:
    bind = op.get_bind()
    held = bind.execute(sa.text(
        "SELECT count(*) FROM control_segments WHERE source = 'policy:hand'")).scalar()
    if held:
        raise CommandError(
            f"{held} control segment(s) have the overall source 'policy:hand', which the schema "
            "before 0006 cannot hold; delete or re-index those episodes before downgrading")
    # The CHECK constraints go first (as plain strings), or SQLite's rebuilt table would keep
    # checks on columns it no longer has.
    with op.batch_alter_table("control_segments") as batch:
        for column, name in PART_COLUMNS.items():
            batch.alter_column(column, existing_type=_source_type(NEW_SOURCES, name),
                               type_=sa.String(32), existing_nullable=False)
        batch.alter_column("source", existing_type=_source_type(NEW_SOURCES, "control_source"),
                           type_=sa.String(32), existing_nullable=False)
    with op.batch_alter_table("control_segments") as batch:
        for column in PART_COLUMNS:
            batch.drop_column(column)
        batch.alter_column("source", existing_type=sa.String(32),
                           type_=_source_type(OLD_SOURCES, "control_source"),
                           existing_nullable=False)
