"""API keys: who may call the server, in which role (`protocol.vocabulary.Role`).

The index never holds a key itself, only its digest: the server computes it (an HMAC with its
secret, `server.auth.keys`) and looks a key up by its id, which the key carries in clear. Keys
are revoked, never deleted, so that "which key created this session" (`SessionCreator`) stays
answerable after the key is gone.

The creator is a table of its own rather than a column of ``sessions``: the session row is the
journal's (`server.sessions.db_journal` writes it), the creator is the REST API's business, and
a table beside it leaves the session model, and every older revision's view of it, alone.
"""

from __future__ import annotations

import uuid
from datetime import datetime

from sqlalchemy import ForeignKey, String, func, select
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base, string_enum
from storage.db.database import Transaction
from storage.db.ids import new_id
from storage.db.models import CollectionSession
from storage.db.rows import as_uuid, fetch, insert
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import Role, parse_enum, validate_name
from storage.errors import InvalidValueError

DIGEST_LENGTH = 64
"""Hex characters of a key's digest (HMAC-SHA256)."""


class ApiKey(Base):
    """One API key: its holder's name, its role, the digest of its secret and its history."""

    __tablename__ = "api_keys"

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    name: Mapped[str] = mapped_column(String(128), index=True)
    """Who holds it. An operator key acts as the operator of this name (its sessions, episodes
    and calibrations are those of the operator so named)."""
    role: Mapped[Role] = mapped_column(string_enum(Role, "api_key_role"))
    digest: Mapped[str] = mapped_column(String(DIGEST_LENGTH))
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    last_used_at: Mapped[datetime | None]
    revoked_at: Mapped[datetime | None]

    @property
    def active(self) -> bool:
        return self.revoked_at is None


class SessionCreator(Base):
    """Which API key created a session (sessions from before keys have no row)."""

    __tablename__ = "session_creators"

    session_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("sessions.id", ondelete="CASCADE"), primary_key=True
    )
    key_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("api_keys.id", ondelete="RESTRICT"), index=True
    )
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


def create_api_key(tx: Transaction, *, name: str, role: Role | str, digest: str,
                   key_id: uuid.UUID | None = None) -> ApiKey:
    """A new key row. ``key_id`` is given when the digest covers it (as the server's does)."""
    if not isinstance(digest, str) or len(digest) != DIGEST_LENGTH:
        raise InvalidValueError(f"a key digest is {DIGEST_LENGTH} hex characters")
    row = ApiKey(id=key_id or new_id(), name=validate_name(name, "key name"),
                 role=parse_enum(Role, role, "role"), digest=digest, created_at=utc_now())
    return insert(tx, row, "key id collision")


def get_api_key(tx: Transaction, key_id: uuid.UUID | str) -> ApiKey:
    """The key with this id (revoked or not); `NotFoundError` if none."""
    return fetch(tx, ApiKey, key_id)


def find_api_key(tx: Transaction, key_id: uuid.UUID) -> ApiKey | None:
    return tx.get(ApiKey, key_id)


def list_api_keys(tx: Transaction, *, include_revoked: bool = True) -> list[ApiKey]:
    """Keys oldest first."""
    query = select(ApiKey).order_by(ApiKey.created_at, ApiKey.id)
    if not include_revoked:
        query = query.where(ApiKey.revoked_at.is_(None))
    return list(tx.scalars(query))


def count_api_keys(tx: Transaction, *, active_only: bool = False) -> int:
    query = select(func.count()).select_from(ApiKey)
    if active_only:
        query = query.where(ApiKey.revoked_at.is_(None))
    return int(tx.scalar(query) or 0)


def revoke_api_key(tx: Transaction, key_id: uuid.UUID | str, *,
                   at: datetime | None = None) -> ApiKey:
    """Revoke the key (idempotent: a revoked key keeps its first revocation time)."""
    row = fetch(tx, ApiKey, key_id, for_update=True)
    if row.revoked_at is None:
        row.revoked_at = utc_now() if at is None else require_utc(at, "at")
        tx.flush()
    return row


def touch_api_key(tx: Transaction, key_id: uuid.UUID, *, at: datetime | None = None) -> None:
    """Record a use of the key (a missing key is ignored: it may have been revoked and is
    refused on its next use anyway)."""
    row = tx.get(ApiKey, key_id)
    if row is not None:
        row.last_used_at = utc_now() if at is None else require_utc(at, "at")
        tx.flush()


def set_session_creator(tx: Transaction, session_id: uuid.UUID | str,
                        key_id: uuid.UUID | str) -> SessionCreator:
    """Record which key created the session (once; `ConflictError` for a second time)."""
    session = fetch(tx, CollectionSession, session_id)
    key = fetch(tx, ApiKey, key_id)
    return insert(tx, SessionCreator(session_id=session.id, key_id=key.id, created_at=utc_now()),
                  f"session {session.id} already has a creator")


def session_creator(tx: Transaction, session_id: uuid.UUID | str) -> ApiKey | None:
    """The key that created the session, or None (a session from before keys)."""
    query = (select(ApiKey).join(SessionCreator, SessionCreator.key_id == ApiKey.id)
             .where(SessionCreator.session_id == as_uuid(session_id, "session id")))
    return tx.scalars(query).one_or_none()
