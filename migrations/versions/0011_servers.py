"""servers sharing the database: their leases, and which server runs each session

Revision ID: 0011
Revises: 0010
Create Date: 2027-02-22 12:00:00

Several `tandem serve` processes may share one database. `servers` holds one row per server
(its stable id, public URL and lease); `sessions.server_id` names the server whose worker runs
the session. NULL for every session recorded before this revision: a single server owned them,
and that server's next start reconciles them as before.

The downgrade drops both; nothing else refers to them.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0011"
down_revision: str | None = "0010"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def _time(name: str, *, nullable: bool) -> sa.Column:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def upgrade() -> None:
    op.create_table(
        "servers",
        sa.Column("id", sa.String(64), primary_key=True),
        sa.Column("public_url", sa.String(512), nullable=True),
        _time("started_at", nullable=False),
        _time("renewed_at", nullable=False),
        _time("lease_expires_at", nullable=False),
        _time("stopped_at", nullable=True),
        _time("reaped_at", nullable=True),
    )
    op.create_index("ix_servers_lease_expires_at", "servers", ["lease_expires_at"])
    with op.batch_alter_table("sessions") as batch:
        batch.add_column(sa.Column("server_id", sa.String(64), nullable=True))
        batch.create_index("ix_sessions_server_id", ["server_id"])


def downgrade() -> None:
    with op.batch_alter_table("sessions") as batch:
        batch.drop_index("ix_sessions_server_id")
        batch.drop_column("server_id")
    op.drop_index("ix_servers_lease_expires_at", table_name="servers")
    op.drop_table("servers")
