"""api keys with roles, and which key created each session

Revision ID: 0005
Revises: 0004
Create Date: 2027-02-01 12:00:00

`api_keys` holds each key's holder name, role, the HMAC digest of its secret (never the key),
and when it was created, last used and revoked. `session_creators` names the key that created a
session (sessions from before this revision have no row).

The role list is written out: a revision is frozen history and must not follow the enum.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

ROLES = ("operator", "trainer", "admin")


def upgrade() -> None:
    op.create_table(
        "api_keys",
        sa.Column("id", sa.Uuid(), nullable=False),
        sa.Column("name", sa.String(length=128), nullable=False),
        sa.Column("role", sa.Enum(*ROLES, name="api_key_role", native_enum=False,
                                  create_constraint=True, length=32), nullable=False),
        sa.Column("digest", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("last_used_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_api_keys")),
    )
    with op.batch_alter_table("api_keys", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_api_keys_name"), ["name"], unique=False)

    op.create_table(
        "session_creators",
        sa.Column("session_id", sa.Uuid(), nullable=False),
        sa.Column("key_id", sa.Uuid(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(["key_id"], ["api_keys.id"],
                                name=op.f("fk_session_creators_key_id_api_keys"),
                                ondelete="RESTRICT"),
        sa.ForeignKeyConstraint(["session_id"], ["sessions.id"],
                                name=op.f("fk_session_creators_session_id_sessions"),
                                ondelete="CASCADE"),
        sa.PrimaryKeyConstraint("session_id", name=op.f("pk_session_creators")),
    )
    with op.batch_alter_table("session_creators", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_session_creators_key_id"), ["key_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("session_creators", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_session_creators_key_id"))
    op.drop_table("session_creators")

    with op.batch_alter_table("api_keys", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_api_keys_name"))

    op.drop_table("api_keys")
