"""drop devices.calibration: the calibrations table is the one calibration store

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-13 17:00:00

0001 gave every device a free-form JSON calibration; 0002 added `calibrations`, keyed by
(operator, device kind, device model), which the bridges and the REST API use. Two stores for
one fact drift apart, so the device column goes. A downgrade restores the (empty) column.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from sqlalchemy.dialects import postgresql

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("devices") as batch:  # batch: SQLite cannot drop a column in place
        batch.drop_column("calibration")


def downgrade() -> None:
    with op.batch_alter_table("devices") as batch:
        batch.add_column(
            sa.Column(
                "calibration",
                sa.JSON().with_variant(postgresql.JSONB(), "postgresql"),
                nullable=True,
            )
        )
