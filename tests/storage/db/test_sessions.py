import uuid

import pytest

from storage.db import (
    Database,
    SessionFilter,
    SessionStatus,
    count_sessions,
    create_operator,
    create_session,
    get_session,
    list_sessions,
    set_session_status,
)
from storage.errors import InvalidStateError, InvalidValueError, NotFoundError
from tests.storage.db.helpers import at, new_session


def test_create_and_get_a_session(database: Database) -> None:
    with database.transaction() as tx:
        alice = create_operator(tx, "alice")
        created = create_session(
            tx,
            task="stack",
            robot="panda",
            mode="assisted",
            operator_id=alice.id,
            seed=2**40,
            config={"device": "vr"},
        )
    with database.read() as tx:
        row = get_session(tx, created.id)
    assert (row.task, row.robot, row.mode, row.seed) == ("stack", "panda", "assisted", 2**40)
    assert row.status is SessionStatus.STARTING
    assert row.operator_id == alice.id and row.config == {"device": "vr"}
    assert row.started_at is None and row.ended_at is None


def test_create_session_refuses_bad_input(database: Database) -> None:
    with database.transaction() as tx:
        with pytest.raises(InvalidValueError, match="task"):
            create_session(tx, task="", robot="panda", mode="teleop")
        with pytest.raises(InvalidValueError, match="seed"):
            create_session(tx, task="t", robot="panda", mode="teleop", seed=1.5)  # type: ignore[arg-type]
        with pytest.raises(InvalidValueError, match="64 bits"):
            create_session(tx, task="t", robot="panda", mode="teleop", seed=2**64)
        with pytest.raises(NotFoundError):
            create_session(tx, task="t", robot="panda", mode="teleop", operator_id=uuid.uuid4())


def _seed_sessions(database: Database) -> dict[str, uuid.UUID]:
    ids: dict[str, uuid.UUID] = {}
    with database.transaction() as tx:
        alice = create_operator(tx, "alice")
        bob = create_operator(tx, "bob")
        rows = [
            ("a1", "pick_place", "xarm7_ability", "teleop", alice, 0),
            ("a2", "stack", "xarm7_ability", "assisted", alice, 10),
            ("b1", "pick_place", "panda", "teleop", bob, 20),
            ("b2", "insertion", "panda", "corrective", bob, 30),
            ("x", "pick_place", "panda", "teleop", None, 40),
        ]
        for name, task, robot, mode, operator, seconds in rows:
            session = create_session(
                tx,
                task=task,
                robot=robot,
                mode=mode,
                created_at=at(seconds),
                operator_id=None if operator is None else operator.id,
            )
            ids[name] = session.id
        set_session_status(tx, ids["b1"], "running", at=at(21))
        set_session_status(tx, ids["b2"], "running", at=at(31))
        set_session_status(tx, ids["b2"], "ended", at=at(50), reason="operator left")
    return ids


def _names(ids: dict[str, uuid.UUID], rows: list) -> list[str]:  # type: ignore[type-arg]
    by_id = {value: key for key, value in ids.items()}
    return [by_id[row.id] for row in rows]


@pytest.mark.parametrize(
    ("criteria", "expected"),
    [
        (SessionFilter(), ["x", "b2", "b1", "a2", "a1"]),
        (SessionFilter(task="pick_place"), ["x", "b1", "a1"]),
        (SessionFilter(robot="panda", mode="teleop"), ["x", "b1"]),
        (SessionFilter(operator="alice"), ["a2", "a1"]),
        (SessionFilter(operator="nobody"), []),
        (SessionFilter(status=(SessionStatus.RUNNING, SessionStatus.ENDED)), ["b2", "b1"]),
        (SessionFilter(created_after=at(10), created_before=at(30)), ["b1", "a2"]),
        (SessionFilter(sort="created_at"), ["a1", "a2", "b1", "b2", "x"]),
        (SessionFilter(sort="created_at", limit=2, offset=1), ["a2", "b1"]),
        (SessionFilter(sort="-started_at"), ["b2", "b1", "x", "a2", "a1"]),  # NULLs last
        (SessionFilter(sort="task"), ["b2", "a1", "b1", "x", "a2"]),  # ties by id
    ],
)
def test_list_sessions_filters_sorts_and_pages(
    database: Database, criteria: SessionFilter, expected: list[str]
) -> None:
    ids = _seed_sessions(database)
    with database.read() as tx:
        assert _names(ids, list_sessions(tx, criteria)) == expected
        assert count_sessions(tx, criteria) == len(
            _names(ids, list_sessions(tx, criteria.without_page()))
        )


def test_list_sessions_by_operator_id(database: Database) -> None:
    ids = _seed_sessions(database)
    with database.read() as tx:
        alice_id = get_session(tx, ids["a1"]).operator_id
        assert _names(ids, list_sessions(tx, SessionFilter(operator_id=alice_id))) == ["a2", "a1"]


def test_session_status_transitions(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        set_session_status(tx, session.id, SessionStatus.RUNNING, at=at(1))
        set_session_status(tx, session.id, "paused", at=at(2))
        set_session_status(tx, session.id, "running", at=at(3))
        ended = set_session_status(tx, session.id, "failed", at=at(4), reason="worker crashed")
    assert ended.started_at == at(1)  # the first start, not the resume
    assert (ended.ended_at, ended.end_reason) == (at(4), "worker crashed")
    with database.transaction() as tx:
        with pytest.raises(InvalidStateError, match="failed"):
            set_session_status(tx, session.id, "running")
        with pytest.raises(InvalidValueError, match="session status"):
            set_session_status(tx, session.id, "exploded")
        # Asking for the status it already has is a no-op, not an error.
        assert set_session_status(tx, session.id, "failed").status is SessionStatus.FAILED


def test_a_session_may_pass_through_ready_as_the_api_shows_it(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        assert session.status is SessionStatus.STARTING
        assert set_session_status(tx, session.id, "ready").status is SessionStatus.READY
        with pytest.raises(InvalidStateError, match="ready"):
            set_session_status(tx, session.id, SessionStatus.STARTING)
        running = set_session_status(tx, session.id, SessionStatus.RUNNING, at=at(2))
        assert running.started_at == at(2)
