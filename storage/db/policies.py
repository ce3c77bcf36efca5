"""Policy versions: every trained checkpoint, numbered per policy kind."""

from __future__ import annotations

import hashlib
import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import func, select

from storage.db.database import Transaction
from storage.db.models import PolicyVersion
from storage.db.rows import fetch, insert, json_object
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import POLICY_SOURCES, validate_identifier
from storage.errors import ConflictError, InvalidValueError, NotFoundError

_REGISTER_ATTEMPTS = 3  # the lock below makes a lost race rare; retry covers the rest


def register_policy_version(
    tx: Transaction,
    *,
    kind: str,
    checkpoint_key: str,
    metrics: dict[str, Any] | None = None,
    parent_id: uuid.UUID | str | None = None,
    created_at: datetime | None = None,
) -> PolicyVersion:
    """Record a new checkpoint of ``kind``; it gets the next version number (1, 2, ...).

    ``checkpoint_key`` is the object-store key of the weights; ``parent_id`` the version it
    was fine-tuned from (must be the same kind).
    """
    validate_identifier(kind, "policy kind")
    if not isinstance(checkpoint_key, str) or not checkpoint_key:
        raise InvalidValueError("checkpoint_key must be a non-empty object key")
    body = json_object(metrics, "metrics")
    parent = None if parent_id is None else fetch(tx, PolicyVersion, parent_id)
    if parent is not None and parent.kind != kind:
        raise InvalidValueError(f"parent {parent.label} is not a {kind} policy")
    moment = utc_now() if created_at is None else require_utc(created_at, "created_at")
    _serialise_numbering(tx, kind)
    for attempt in range(_REGISTER_ATTEMPTS):
        latest = tx.scalar(
            select(func.max(PolicyVersion.version)).where(PolicyVersion.kind == kind)
        )
        row = PolicyVersion(
            kind=kind,
            version=int(latest or 0) + 1,
            checkpoint_key=checkpoint_key,
            metrics=body,
            parent_id=None if parent is None else parent.id,
            created_at=moment,
        )
        try:
            return insert(tx, row, f"{row.label} already exists")
        except ConflictError:
            if attempt == _REGISTER_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")


def get_policy_version(tx: Transaction, version_id: uuid.UUID | str) -> PolicyVersion:
    return fetch(tx, PolicyVersion, version_id)


def find_policy_version(tx: Transaction, kind: str, version: int) -> PolicyVersion:
    """The version numbered ``version`` of ``kind`` (what a ``kind@version`` label names)."""
    row = tx.scalars(
        select(PolicyVersion).where(PolicyVersion.kind == kind, PolicyVersion.version == version)
    ).one_or_none()
    if row is None:
        raise NotFoundError(f"no policy version {kind}@{version}")
    return row


def registered_version(tx: Transaction, label: str | None) -> PolicyVersion | None:
    """The registered version a ``kind@N`` label names, or None: no label, another form (a
    shipped checkpoint's ``kind@shipped+<digest>``, a file's own version) or no such row. What
    a session reports it ran is any of these; only a registered one has a row to point at."""
    kind, _, number = (label or "").partition("@")
    if not kind or not number.isdigit():
        return None
    try:
        return find_policy_version(tx, kind, int(number))
    except NotFoundError:
        return None


def driving_version_id(tx: Transaction, label: str | None, *sources: str) -> uuid.UUID | None:
    """The registered version that drove a control segment whose overall, arm and hand sources
    are `sources`, when one of them is a policy (`POLICY_SOURCES`) and `label` names a
    registered version; else None (a person or hold drove it, or a shipped checkpoint did)."""
    if POLICY_SOURCES.isdisjoint(sources):
        return None
    row = registered_version(tx, label)
    return None if row is None else row.id


def get_latest_policy_version(tx: Transaction, kind: str) -> PolicyVersion | None:
    """The highest-numbered version of ``kind``, or ``None`` if none was trained yet."""
    query = (
        select(PolicyVersion)
        .where(PolicyVersion.kind == validate_identifier(kind, "policy kind"))
        .order_by(PolicyVersion.version.desc())
        .limit(1)
    )
    return tx.scalars(query).one_or_none()


def list_policy_versions(tx: Transaction, *, kind: str | None = None) -> list[PolicyVersion]:
    """All versions (of ``kind``), oldest first."""
    query = select(PolicyVersion).order_by(PolicyVersion.kind, PolicyVersion.version)
    if kind is not None:
        query = query.where(PolicyVersion.kind == kind)
    return list(tx.scalars(query))


def _serialise_numbering(tx: Transaction, kind: str) -> None:
    # Reading max(version) and inserting max+1 races between concurrent trainers. PostgreSQL:
    # a transaction-scoped advisory lock per kind makes them take turns (retrying on the unique
    # violation alone can lose repeatedly under contention). SQLite: Database.transaction
    # already holds the database write lock from BEGIN IMMEDIATE.
    bind = tx.get_bind()
    if bind.dialect.name == "postgresql":
        digest = hashlib.blake2b(f"policy_versions:{kind}".encode(), digest_size=8).digest()
        tx.execute(select(func.pg_advisory_xact_lock(int.from_bytes(digest, "big", signed=True))))
