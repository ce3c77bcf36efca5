"""episodes: rewound branches and their link to the episode that continues them

Revision ID: 0009
Revises: 0008
Create Date: 2027-02-20 12:00:00

An operator can rewind a session: the episode in progress ends with the new status `rewound`
(the abandoned branch, kept, excluded from training by default), and a new episode continues
from the recorded state before one of its steps. `episodes` gains `rewound_from_episode_id`
(the abandoned branch that this episode continues; NULL for every episode that started from a
reset) and `rewound_from_step` (the abandoned branch's step whose state this one starts from),
and `rewound` joins the statuses the CHECK constraint allows.

The downgrade drops the link and refuses to run while an episode is `rewound`, a word the older
schema cannot hold and that no other word would tell truthfully.

The value lists are written out: a revision is frozen history and must not follow the enums.
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op
from alembic.util import CommandError

revision: str = "0009"
down_revision: str | None = "0008"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

OLD_STATUSES = ("running", "succeeded", "failed", "aborted", "interrupted")
NEW_STATUSES = (*OLD_STATUSES, "rewound")
LINK_FK = "fk_episodes_rewound_from_episode_id_episodes"
LINK_INDEX = "ix_episodes_rewound_from_episode_id"


def _status_type(values: Sequence[str]) -> sa.Enum:
    return sa.Enum(*values, name="episode_status", native_enum=False, create_constraint=True,
                   length=32)


def upgrade() -> None:
    # batch: SQLite cannot change a CHECK constraint or add a foreign key in place.
    with op.batch_alter_table("episodes") as batch:
        batch.alter_column("status", existing_type=_status_type(OLD_STATUSES),
                           type_=sa.String(32), existing_nullable=False)
    with op.batch_alter_table("episodes") as batch:
        batch.alter_column("status", existing_type=sa.String(32),
                           type_=_status_type(NEW_STATUSES), existing_nullable=False)
        batch.add_column(sa.Column("rewound_from_episode_id", sa.Uuid(), nullable=True))
        batch.add_column(sa.Column("rewound_from_step", sa.Integer(), nullable=True))
        batch.create_foreign_key(LINK_FK, "episodes", ["rewound_from_episode_id"], ["id"],
                                 ondelete="SET NULL")
        batch.create_index(LINK_INDEX, ["rewound_from_episode_id"])


def downgrade() -> None:
    bind = op.get_bind()
    rewound = bind.execute(sa.text(
        "SELECT count(*) FROM episodes WHERE status = 'rewound'")).scalar()
    if rewound:
        raise CommandError(
            f"{rewound} episode(s) are 'rewound', a status the schema before 0009 cannot hold; "
            "delete or re-index those episodes before downgrading")
    with op.batch_alter_table("episodes") as batch:
        batch.drop_index(LINK_INDEX)
        batch.drop_constraint(LINK_FK, type_="foreignkey")
        batch.drop_column("rewound_from_step")
        batch.drop_column("rewound_from_episode_id")
        batch.alter_column("status", existing_type=_status_type(NEW_STATUSES),
                           type_=sa.String(32), existing_nullable=False)
    with op.batch_alter_table("episodes") as batch:
        batch.alter_column("status", existing_type=sa.String(32),
                           type_=_status_type(OLD_STATUSES), existing_nullable=False)
