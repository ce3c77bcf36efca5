"""Collection sessions: create, look up, list with a :class:`SessionFilter`, move through states."""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import Select, func, select

from storage.db.database import Transaction
from storage.db.filters import SessionFilter, sort_key
from storage.db.models import CollectionSession, Device, Operator
from storage.db.rows import fetch, insert, json_object
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import FINAL_SESSION_STATUSES, SessionStatus, parse_enum, validate_name
from storage.errors import InvalidStateError, InvalidValueError

# The lifecycle the REST API shows (docs/protocol.md). A writer may skip ``ready`` (the
# journal does: readiness matters only to the process that spawned the worker).
_ALLOWED_TRANSITIONS: dict[SessionStatus, frozenset[SessionStatus]] = {
    SessionStatus.STARTING: frozenset({SessionStatus.READY, SessionStatus.RUNNING})
    | FINAL_SESSION_STATUSES,
    SessionStatus.READY: frozenset({SessionStatus.RUNNING}) | FINAL_SESSION_STATUSES,
    SessionStatus.RUNNING: frozenset({SessionStatus.PAUSED}) | FINAL_SESSION_STATUSES,
    SessionStatus.PAUSED: frozenset({SessionStatus.RUNNING}) | FINAL_SESSION_STATUSES,
}


def create_session(
    tx: Transaction,
    *,
    task: str,
    robot: str,
    mode: str,
    operator_id: uuid.UUID | str | None = None,
    device_id: uuid.UUID | str | None = None,
    seed: int | None = None,
    config: dict[str, Any] | None = None,
    created_at: datetime | None = None,
    server_id: str | None = None,
) -> CollectionSession:
    """A new session in status ``starting`` (its worker is not running yet) on ``server_id``."""
    row = CollectionSession(
        task=validate_name(task, "task"),
        robot=validate_name(robot, "robot"),
        mode=validate_name(mode, "mode", max_length=64),
        seed=_seed(seed),
        config=json_object(config, "config"),
        status=SessionStatus.STARTING,
        created_at=utc_now() if created_at is None else require_utc(created_at, "created_at"),
        server_id=server_id,
    )
    if operator_id is not None:
        row.operator_id = fetch(tx, Operator, operator_id).id
    if device_id is not None:
        row.device_id = fetch(tx, Device, device_id).id
    return insert(tx, row, "session id collision")


def get_session(tx: Transaction, session_id: uuid.UUID | str) -> CollectionSession:
    return fetch(tx, CollectionSession, session_id)


def list_sessions(
    tx: Transaction, criteria: SessionFilter | None = None
) -> list[CollectionSession]:
    """Sessions matching ``criteria``, sorted and paged as it says."""
    criteria = criteria or SessionFilter()
    query = _apply_order_and_page(_where(select(CollectionSession), criteria), criteria)
    return list(tx.scalars(query))


def count_sessions(tx: Transaction, criteria: SessionFilter | None = None) -> int:
    """How many sessions match ``criteria`` (limit and offset ignored)."""
    criteria = criteria or SessionFilter()
    query = _where(select(func.count()).select_from(CollectionSession), criteria)
    return int(tx.scalar(query) or 0)


def set_session_status(
    tx: Transaction,
    session_id: uuid.UUID | str,
    status: SessionStatus | str,
    *,
    reason: str | None = None,
    at: datetime | None = None,
) -> CollectionSession:
    """Move a session to ``status`` (starting -> [ready ->] running <-> paused -> ended |
    failed | interrupted).

    ``started_at`` is set the first time it runs; ``ended_at`` and ``end_reason`` when it
    reaches a final status. A transition out of a final status is :class:`InvalidStateError`.
    """
    target = parse_enum(SessionStatus, status, "session status")
    moment = utc_now() if at is None else require_utc(at, "at")
    row = fetch(tx, CollectionSession, session_id, for_update=True)
    if row.status == target:
        return row
    if target not in _ALLOWED_TRANSITIONS.get(row.status, frozenset()):
        raise InvalidStateError(f"session {row.id} is {row.status}; it cannot become {target}")
    row.status = target
    if target == SessionStatus.RUNNING and row.started_at is None:
        row.started_at = moment
    if target in FINAL_SESSION_STATUSES:
        row.ended_at = moment
        row.end_reason = reason
    tx.flush()
    return row


def session_operator_name(tx: Transaction, session_id: uuid.UUID | str) -> str | None:
    """The name of the session's operator (None when it has none); `NotFoundError` for an
    unknown session."""
    row = fetch(tx, CollectionSession, session_id)
    if row.operator_id is None:
        return None
    return tx.scalar(select(Operator.name).where(Operator.id == row.operator_id))


def _seed(seed: int | None) -> int | None:
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise InvalidValueError(f"seed must be an integer, got {seed!r}")
    if seed is not None and not -(2**63) <= seed < 2**63:
        raise InvalidValueError(f"seed must fit in 64 bits, got {seed}")
    return seed


def _where(query: Select[Any], criteria: SessionFilter) -> Select[Any]:
    table = CollectionSession
    if criteria.task is not None:
        query = query.where(table.task == criteria.task)
    if criteria.robot is not None:
        query = query.where(table.robot == criteria.robot)
    if criteria.mode is not None:
        query = query.where(table.mode == criteria.mode)
    if criteria.operator_id is not None:
        query = query.where(table.operator_id == criteria.operator_id)
    if criteria.operator is not None:
        named = select(Operator.id).where(Operator.name == criteria.operator)
        query = query.where(table.operator_id.in_(named))
    if criteria.status:
        query = query.where(table.status.in_(criteria.status))
    if criteria.created_after is not None:
        query = query.where(table.created_at >= criteria.created_after)
    if criteria.created_before is not None:
        query = query.where(table.created_at < criteria.created_before)
    return query


def _apply_order_and_page(query: Select[Any], criteria: SessionFilter) -> Select[Any]:
    name, descending = sort_key(criteria.sort)
    column = getattr(CollectionSession, name)
    ordered = column.desc() if descending else column.asc()
    tiebreak = CollectionSession.id.desc() if descending else CollectionSession.id.asc()
    # NULLS LAST on both backends (their defaults differ), so pages agree across databases.
    query = query.order_by(ordered.nulls_last(), tiebreak)
    if criteria.offset:
        query = query.offset(criteria.offset)
    if criteria.limit is not None:
        query = query.limit(criteria.limit)
    return query
