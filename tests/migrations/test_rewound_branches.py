"""Revision 0009: `rewound` joins the episode statuses and an episode names the branch it was
rewound from (and the step); the downgrade takes the link away and refuses while an episode is
`rewound`."""

from __future__ import annotations

import uuid

import pytest

from storage.db import downgrade_database, upgrade_database
from storage.errors import MigrationError
from tests.migrations.schema import checked_values, columns, execute, uuid_key

OLD = {"running", "succeeded", "failed", "aborted", "interrupted"}


def _episode(url: str, session: uuid.UUID, index: int, status: str, **link: object) -> uuid.UUID:
    episode = uuid.uuid4()
    linked = "".join(f", {name}" for name in link)
    values = "".join(f", :{name}" for name in link)
    execute(url, "INSERT INTO episodes (id, session_id, index_in_session, task, robot, mode, "
                  f"reset_options, status, step_count, started_at, extra{linked}) VALUES (:id, "
                  f":session, :index, 't', 'r', 'm', '{{}}', :status, 0, '2026-01-01 00:00:00', "
                  f"'{{}}'{values})",
             id=uuid_key(url, episode), session=uuid_key(url, session), index=index, status=status,
             **link)
    return episode


def _session(url: str) -> uuid.UUID:
    session = uuid.uuid4()
    execute(url, "INSERT INTO sessions (id, task, robot, mode, status, config, created_at) "
                  "VALUES (:id, 't', 'r', 'm', 'ended', '{}', '2026-01-01 00:00:00')",
             id=uuid_key(url, session))
    return session


def test_0009_adds_the_rewound_status_and_the_link_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0008")
    session = _session(database_url)
    _episode(database_url, session, 0, "failed")
    assert checked_values(database_url, "episodes", "status") == OLD
    assert "rewound_from_episode_id" not in columns(database_url, "episodes")

    assert upgrade_database(database_url, "0009") == "0009"
    assert checked_values(database_url, "episodes", "status") == OLD | {"rewound"}
    branch = _episode(database_url, session, 1, "rewound")
    _episode(database_url, session, 2, "succeeded",
             rewound_from_episode_id=uuid_key(database_url, branch), rewound_from_step=17)
    rows = execute(database_url, "SELECT index_in_session, status, rewound_from_step FROM "
                                  "episodes ORDER BY index_in_session")
    assert rows == [(0, "failed", None), (1, "rewound", None), (2, "succeeded", 17)]
    with pytest.raises(Exception, match="(?i)check|constraint"):
        _episode(database_url, session, 3, "abandoned")

    with pytest.raises(MigrationError, match="rewound"):
        downgrade_database(database_url, "0008")
    execute(database_url, "DELETE FROM episodes WHERE status = 'rewound'")
    downgrade_database(database_url, "0008")
    link = {"rewound_from_episode_id", "rewound_from_step"}
    assert link.isdisjoint(columns(database_url, "episodes"))
    assert checked_values(database_url, "episodes", "status") == OLD
    assert [r[0] for r in execute(database_url, "SELECT status FROM episodes ORDER BY "
                                                 "index_in_session")] == ["failed", "succeeded"]
