"""Revision 0009: `rewound` joins the episode statuses and an episode names the branch it was
rewound from (and the step); the downgrade takes the link away and refuses while an episode is
`rewound`."""

from __future__ import annotations

import uuid

import pytest
from sqlalchemy import inspect, text

from storage.db import downgrade_database, upgrade_database
from storage.db.engine import create_database_engine
from storage.errors import MigrationError
from tests.migrations.test_vocabulary import _checked_values

OLD = {"running", "succeeded", "failed", "aborted", "interrupted"}


def _execute(url: str, statement: str, **values: object) -> list[tuple]:
    engine = create_database_engine(url)
    try:
        with engine.begin() as tx:
            result = tx.execute(text(statement), values)
            return [tuple(r) for r in result] if result.returns_rows else []
    finally:
        engine.dispose()


def _columns(url: str) -> set[str]:
    engine = create_database_engine(url)
    try:
        return {c["name"] for c in inspect(engine).get_columns("episodes")}
    finally:
        engine.dispose()


def _key(url: str, value: uuid.UUID) -> str:
    return value.hex if url.startswith("sqlite") else str(value)


def _episode(url: str, session: uuid.UUID, index: int, status: str, **link: object) -> uuid.UUID:
    episode = uuid.uuid4()
    columns = "".join(f", {name}" for name in link)
    values = "".join(f", :{name}" for name in link)
    _execute(url, "INSERT INTO episodes (id, session_id, index_in_session, task, robot, mode, "
                  f"reset_options, status, step_count, started_at, extra{columns}) VALUES (:id, "
                  f":session, :index, 't', 'r', 'm', '{{}}', :status, 0, '2026-01-01 00:00:00', "
                  f"'{{}}'{values})",
             id=_key(url, episode), session=_key(url, session), index=index, status=status,
             **link)
    return episode


def _session(url: str) -> uuid.UUID:
    session = uuid.uuid4()
    _execute(url, "INSERT INTO sessions (id, task, robot, mode, status, config, created_at) "
                  "VALUES (:id, 't', 'r', 'm', 'ended', '{}', '2026-01-01 00:00:00')",
             id=_key(url, session))
    return session


def test_0009_adds_the_rewound_status_and_the_link_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0008")
    session = _session(database_url)
    _episode(database_url, session, 0, "failed")
    assert _checked_values(database_url, "episodes", "status") == OLD
    assert "rewound_from_episode_id" not in _columns(database_url)

    assert upgrade_database(database_url, "0009") == "0009"
    assert _checked_values(database_url, "episodes", "status") == OLD | {"rewound"}
    branch = _episode(database_url, session, 1, "rewound")
    _episode(database_url, session, 2, "succeeded",
             rewound_from_episode_id=_key(database_url, branch), rewound_from_step=17)
    rows = _execute(database_url, "SELECT index_in_session, status, rewound_from_step FROM "
                                  "episodes ORDER BY index_in_session")
    assert rows == [(0, "failed", None), (1, "rewound", None), (2, "succeeded", 17)]
    with pytest.raises(Exception, match="(?i)check|constraint"):
        _episode(database_url, session, 3, "abandoned")

    with pytest.raises(MigrationError, match="rewound"):
        downgrade_database(database_url, "0008")
    _execute(database_url, "DELETE FROM episodes WHERE status = 'rewound'")
    downgrade_database(database_url, "0008")
    assert {"rewound_from_episode_id", "rewound_from_step"}.isdisjoint(_columns(database_url))
    assert _checked_values(database_url, "episodes", "status") == OLD
    assert [r[0] for r in _execute(database_url, "SELECT status FROM episodes ORDER BY "
                                                 "index_in_session")] == ["failed", "succeeded"]
