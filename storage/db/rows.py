"""Helpers every repository module uses: fetch-or-NotFound, insert-or-Conflict."""

from __future__ import annotations

import math
import uuid
from typing import Any, TypeVar

from sqlalchemy.exc import IntegrityError

from storage.db.base import Base
from storage.db.database import Transaction
from storage.errors import ConflictError, InvalidValueError, NotFoundError

M = TypeVar("M", bound=Base)


def as_uuid(value: uuid.UUID | str, field: str) -> uuid.UUID:
    """``value`` as a UUID; a malformed id is bad input, not a missing row."""
    if isinstance(value, uuid.UUID):
        return value
    try:
        return uuid.UUID(str(value))
    except ValueError:
        raise InvalidValueError(f"{field} must be a UUID, got {value!r}") from None


def fetch(
    tx: Transaction, model: type[M], row_id: uuid.UUID | str, *, for_update: bool = False
) -> M:
    """The row of ``model`` with this id, or :class:`NotFoundError`.

    ``for_update`` locks the row on PostgreSQL for a read-check-write transition (SQLite
    transactions opened by ``Database.transaction`` already hold the write lock).
    """
    key = as_uuid(row_id, f"{model.__tablename__} id")
    row = tx.get(model, key, with_for_update=for_update)
    if row is None:
        raise NotFoundError(f"no {model.__tablename__[:-1].replace('_', ' ')} with id {key}")
    return row


def insert(tx: Transaction, row: M, conflict: str) -> M:
    """Add and flush ``row`` inside a savepoint; a uniqueness violation becomes ConflictError.

    The savepoint keeps the caller's transaction usable after the failed insert (PostgreSQL
    aborts the whole transaction on an error otherwise).
    """
    try:
        with tx.begin_nested():
            tx.add(row)
    except IntegrityError as exc:
        raise ConflictError(f"{conflict} ({_first_line(exc)})") from exc
    return row


def json_object(value: Any, field: str) -> dict[str, Any]:
    """``value`` (``None`` meaning empty) if it is a dict with string keys, else bad input."""
    if value is None:
        return {}
    if not isinstance(value, dict) or not all(isinstance(key, str) for key in value):
        raise InvalidValueError(f"{field} must be a JSON object (dict with str keys)")
    return dict(value)


def non_negative_int(value: Any, field: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise InvalidValueError(f"{field} must be a non-negative integer, got {value!r}")
    return value


def optional_float(value: Any, field: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InvalidValueError(f"{field} must be a finite number, got {value!r}")
    return float(value)


def _first_line(exc: IntegrityError) -> str:
    return str(exc.orig).strip().splitlines()[0] if exc.orig is not None else str(exc)
