"""API key rows: created with a digest, found by id, listed, revoked once, touched; and the
session's creator and operator name."""

from __future__ import annotations

import uuid
from datetime import UTC, datetime

import pytest

from protocol.vocabulary import Role
from storage.db import (
    Database,
    count_api_keys,
    create_api_key,
    create_operator,
    create_session,
    find_api_key,
    get_api_key,
    list_api_keys,
    revoke_api_key,
    session_creator,
    session_operator_name,
    set_session_creator,
    touch_api_key,
)
from storage.errors import InvalidValueError, NotFoundError

DIGEST = "d" * 64


def test_a_key_row_holds_name_role_and_digest_only(database: Database) -> None:
    with database.transaction() as tx:
        key = create_api_key(tx, name="alice", role="operator", digest=DIGEST)
    with database.read() as tx:
        row = get_api_key(tx, key.id)
        assert (row.name, row.role, row.digest, row.active) == ("alice", Role.OPERATOR, DIGEST,
                                                                True)
        assert row.last_used_at is None and row.revoked_at is None
        assert find_api_key(tx, uuid.uuid4()) is None
        with pytest.raises(NotFoundError):
            get_api_key(tx, uuid.uuid4())


@pytest.mark.parametrize(("name", "role", "digest"), [
    (" ", "operator", DIGEST), ("alice", "root", DIGEST), ("alice", "admin", "short")])
def test_bad_keys_are_refused(database: Database, name: str, role: str, digest: str) -> None:
    with database.transaction() as tx, pytest.raises(InvalidValueError):
        create_api_key(tx, name=name, role=role, digest=digest)


def test_revoke_is_once_and_lists_and_counts_follow(database: Database) -> None:
    with database.transaction() as tx:
        first = create_api_key(tx, name="admin", role=Role.ADMIN, digest=DIGEST)
        second = create_api_key(tx, name="trainer", role=Role.TRAINER, digest=DIGEST)
    when = datetime(2027, 1, 1, tzinfo=UTC)
    with database.transaction() as tx:
        assert revoke_api_key(tx, second.id, at=when).revoked_at == when
        assert revoke_api_key(tx, second.id).revoked_at == when  # idempotent
        touch_api_key(tx, first.id, at=when)
        touch_api_key(tx, uuid.uuid4())  # a vanished key is no error
    with database.read() as tx:
        assert [k.id for k in list_api_keys(tx)] == [first.id, second.id]
        assert [k.id for k in list_api_keys(tx, include_revoked=False)] == [first.id]
        assert (count_api_keys(tx), count_api_keys(tx, active_only=True)) == (2, 1)
        assert get_api_key(tx, first.id).last_used_at == when


def test_a_session_knows_its_creator_and_its_operator(database: Database) -> None:
    with database.transaction() as tx:
        alice = create_operator(tx, "alice")
        mine = create_session(tx, task="stack", robot="panda", mode="teleop",
                              operator_id=alice.id)
        nobody = create_session(tx, task="stack", robot="panda", mode="teleop")
        key = create_api_key(tx, name="alice", role="operator", digest=DIGEST)
        set_session_creator(tx, mine.id, key.id)
    with database.read() as tx:
        creator = session_creator(tx, mine.id)
        assert creator is not None and creator.id == key.id
        assert session_creator(tx, nobody.id) is None
        assert session_operator_name(tx, mine.id) == "alice"
        assert session_operator_name(tx, nobody.id) is None
        with pytest.raises(NotFoundError):
            session_operator_name(tx, uuid.uuid4())
