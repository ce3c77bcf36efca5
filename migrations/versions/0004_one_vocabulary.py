"""one vocabulary: a new session is `starting` in the index too; control events are `control`

Revision ID: 0004
Revises: 0003
Create Date: 2027-01-20 12:00:00

The REST API and the index had two session-status enums: a session's first row said `created`
where the API said `starting`, and the index had no `ready`. Both now use
`protocol.vocabulary.SessionStatus`, so the rows say `starting` and `ready` is a value the
column may hold. The event the wire calls `control` was `control_change` in the index (and in
the recordings); its rows are renamed. Recordings are never rewritten: their readers accept the
old name (`protocol.vocabulary.LEGACY_EVENT_KINDS`).

The value lists are written out: a revision is frozen history and must not follow the enums.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_STATUSES = ("created", "running", "paused", "ended", "failed", "interrupted")
NEW_STATUSES = ("starting", "ready", "running", "paused", "ended", "failed", "interrupted")


def _status_type(values: Sequence[str]) -> sa.Enum:
    return sa.Enum(*values, name="session_status", native_enum=False, create_constraint=True,
                   length=32)


def _retype_status(old: sa.types.TypeEngine[str], new: sa.types.TypeEngine[str]) -> None:
    # batch: SQLite cannot change a CHECK constraint in place (it rebuilds the table)
    with op.batch_alter_table("sessions") as batch:
        batch.alter_column("status", existing_type=old, type_=new, existing_nullable=False)


def _rename_status(old: str, new: str) -> None:
    # The CHECK constraint is off while the values change (the old one refuses the new word).
    op.execute(sa.text("UPDATE sessions SET status = :new WHERE status = :old")
               .bindparams(old=old, new=new))


def _rename_event_kind(old: str, new: str) -> None:
    op.execute(sa.text("UPDATE events SET kind = :new WHERE kind = :old")
               .bindparams(old=old, new=new))


def upgrade() -> None:
    _retype_status(_status_type(OLD_STATUSES), sa.String(32))
    _rename_status("created", "starting")
    _retype_status(sa.String(32), _status_type(NEW_STATUSES))
    _rename_event_kind("control_change", "control")


def downgrade() -> None:
    _rename_event_kind("control", "control_change")
    _retype_status(_status_type(NEW_STATUSES), sa.String(32))
    # The old index had no word for a worker that is up but not started: it was `created`.
    _rename_status("ready", "created")
    _rename_status("starting", "created")
    _retype_status(sa.String(32), _status_type(OLD_STATUSES))
