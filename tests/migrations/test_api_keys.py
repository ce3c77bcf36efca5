"""Revision 0005 adds `api_keys` and `session_creators` beside existing sessions, and its
downgrade takes them away again without touching the sessions."""

from __future__ import annotations

import uuid

import pytest
from sqlalchemy import text

from storage.db import (
    Database,
    create_api_key,
    downgrade_database,
    session_creator,
    set_session_creator,
    upgrade_database,
)
from storage.db.engine import create_database_engine
from storage.errors import ConflictError, NotFoundError
from tests.migrations.schema import tables


def _seed_at_0004(url: str) -> uuid.UUID:
    session_id = uuid.uuid4()
    engine = create_database_engine(url)
    key = (lambda u: u.hex) if url.startswith("sqlite") else str
    try:
        with engine.begin() as tx:
            tx.execute(text(
                "INSERT INTO sessions (id, task, robot, mode, status, config, created_at) "
                "VALUES (:id, 't', 'r', 'm', 'ended', '{}', '2026-01-01 00:00:00')"),
                {"id": key(session_id)})
    finally:
        engine.dispose()
    return session_id


def test_0005_adds_keys_beside_existing_sessions_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0004")
    session_id = _seed_at_0004(database_url)

    assert upgrade_database(database_url, "0005") == "0005"
    assert {"api_keys", "session_creators"} <= tables(database_url)
    # The repository functions read through today's models: give them today's schema (later
    # revisions add columns to sessions), then come back down through 0005's downgrade.
    upgrade_database(database_url)
    with Database.open(database_url) as db, db.transaction() as tx:
        assert session_creator(tx, session_id) is None  # a session from before keys
        key = create_api_key(tx, name="alice", role="operator", digest="a" * 64)
        set_session_creator(tx, session_id, key.id)
    with Database.open(database_url) as db, db.read() as tx:
        creator = session_creator(tx, session_id)
        assert creator is not None and creator.id == key.id and creator.name == "alice"
    with Database.open(database_url) as db, db.transaction() as tx, pytest.raises(ConflictError):
        set_session_creator(tx, session_id, key.id)  # once
    with Database.open(database_url) as db, db.transaction() as tx, pytest.raises(NotFoundError):
        set_session_creator(tx, uuid.uuid4(), key.id)  # no such session

    assert downgrade_database(database_url, "0004") == "0004"
    assert not {"api_keys", "session_creators"} & tables(database_url)
    engine = create_database_engine(database_url)
    try:
        with engine.connect() as tx:
            assert tx.execute(text("SELECT count(*) FROM sessions")).scalar() == 1
    finally:
        engine.dispose()
