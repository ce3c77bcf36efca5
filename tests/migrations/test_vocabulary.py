"""The index holds the shared vocabulary: its CHECK constraints list exactly the enums' values,
and revision 0004 moved older rows onto it (``created`` → ``starting``, ``control_change`` →
``control``) and back."""

from __future__ import annotations

import uuid
from enum import StrEnum

import pytest
from sqlalchemy import text

from protocol.vocabulary import (
    ControlSource,
    EpisodeStatus,
    Role,
    SessionStatus,
    TrainingRunStatus,
)
from storage.db import (
    Database,
    EventKind,
    downgrade_database,
    list_events,
    set_session_status,
    upgrade_database,
)
from storage.db.engine import create_database_engine
from storage.errors import InvalidValueError
from tests.migrations.schema import checked_values

STORED_ENUMS: dict[tuple[str, str], type[StrEnum]] = {
    ("sessions", "status"): SessionStatus,
    ("episodes", "status"): EpisodeStatus,
    ("control_segments", "source"): ControlSource,
    ("training_runs", "status"): TrainingRunStatus,
    ("api_keys", "role"): Role,
}


def test_every_stored_enum_is_the_check_constraint_at_head(database_url: str) -> None:
    upgrade_database(database_url)
    for (table, column), enum in STORED_ENUMS.items():
        assert checked_values(database_url, table, column) == {m.value for m in enum}, table


def _seed_at_0003(url: str) -> tuple[uuid.UUID, uuid.UUID]:
    """A session row as 0003 wrote it (``created``), with one ``control_change`` event."""
    session_id, episode_id = uuid.uuid4(), uuid.uuid4()
    engine = create_database_engine(url)
    key = (lambda u: u.hex) if url.startswith("sqlite") else str
    try:
        with engine.begin() as tx:
            tx.execute(text(
                "INSERT INTO sessions (id, task, robot, mode, status, config, created_at) "
                "VALUES (:id, 't', 'r', 'm', 'created', '{}', '2026-01-01 00:00:00')"),
                {"id": key(session_id)})
            tx.execute(text(
                "INSERT INTO episodes (id, session_id, index_in_session, task, robot, mode, "
                "reset_options, status, step_count, started_at, extra) VALUES (:id, :session, "
                "0, 't', 'r', 'm', '{}', 'running', 0, '2026-01-01 00:00:00', '{}')"),
                {"id": key(episode_id), "session": key(session_id)})
            for kind in ("control_change", "episode_start"):
                tx.execute(text(
                    "INSERT INTO events (id, session_id, episode_id, kind, occurred_at, payload) "
                    "VALUES (:id, :session, :episode, :kind, '2026-01-01 00:00:00', '{}')"),
                    {"id": key(uuid.uuid4()), "session": key(session_id),
                     "episode": key(episode_id), "kind": kind})
    finally:
        engine.dispose()
    return session_id, episode_id


def _stored(url: str) -> tuple[list[str], list[str]]:
    engine = create_database_engine(url)
    try:
        with engine.connect() as tx:
            statuses = [r[0] for r in tx.execute(text("SELECT status FROM sessions"))]
            kinds = sorted(r[0] for r in tx.execute(text("SELECT kind FROM events")))
    finally:
        engine.dispose()
    return statuses, kinds


def test_0004_moves_old_rows_onto_the_vocabulary_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0003")
    session_id, episode_id = _seed_at_0003(database_url)

    assert upgrade_database(database_url, "0004") == "0004"
    assert _stored(database_url) == (["starting"], ["control", "episode_start"])
    # The repository functions read through today's models: give them today's schema (later
    # revisions add columns), then come back down through this revision's downgrade.
    upgrade_database(database_url)
    with Database.open(database_url) as db, db.transaction() as tx:
        # The old control change reads under its new name, and by its old one.
        for kind in (EventKind.CONTROL, "control_change"):
            assert [e.kind for e in list_events(tx, episode_id=episode_id, kind=kind)] == [
                "control"]
        assert set_session_status(tx, session_id, SessionStatus.READY).status is (
            SessionStatus.READY)
    with Database.open(database_url) as db, db.transaction() as tx, pytest.raises(
            InvalidValueError):
        set_session_status(tx, session_id, "created")

    assert downgrade_database(database_url, "0003") == "0003"
    assert _stored(database_url) == (["created"], ["control_change", "episode_start"])
    assert checked_values(database_url, "sessions", "status") == {
        "created", "running", "paused", "ended", "failed", "interrupted"}
