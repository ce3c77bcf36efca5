"""Server leases: who is alive among the servers sharing the database, and what a dead one
leaves behind (`storage.db.server_models`)."""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime, timedelta

from sqlalchemy import select, update

from storage.db.database import Transaction
from storage.db.episodes import mark_unfinished_interrupted
from storage.db.server_models import SERVER_ID_LENGTH, SessionServer
from storage.db.types import require_utc, utc_now
from storage.errors import InvalidValueError


def _moment(at: datetime | None) -> datetime:
    return utc_now() if at is None else require_utc(at, "at")


def _check_id(server_id: str) -> str:
    if not isinstance(server_id, str) or not server_id or len(server_id) > SERVER_ID_LENGTH:
        raise InvalidValueError(f"a server id is 1-{SERVER_ID_LENGTH} characters, "
                                f"got {server_id!r}")
    return server_id


def register_server(tx: Transaction, server_id: str, *, public_url: str | None, lease_s: float,
                    at: datetime | None = None) -> SessionServer:
    """Announce a (re)started server and take its first lease."""
    moment = _moment(at)
    row = tx.get(SessionServer, _check_id(server_id), with_for_update=True)
    if row is None:
        row = SessionServer(id=server_id)
        tx.add(row)
    row.public_url = public_url
    row.started_at = row.renewed_at = moment
    row.lease_expires_at = moment + timedelta(seconds=lease_s)
    row.stopped_at = row.reaped_at = None
    tx.flush()
    return row


@dataclass(frozen=True)
class Renewal:
    renewed: bool
    """False: the row is gone (someone deleted it); register again."""
    was_reaped: bool
    """Another server had given this one up for dead and interrupted its sessions."""


def renew_lease(tx: Transaction, server_id: str, *, lease_s: float,
                at: datetime | None = None) -> Renewal:
    moment = _moment(at)
    row = tx.get(SessionServer, _check_id(server_id), with_for_update=True)
    if row is None:
        return Renewal(renewed=False, was_reaped=False)
    was_reaped = row.reaped_at is not None
    row.renewed_at = moment
    row.lease_expires_at = moment + timedelta(seconds=lease_s)
    row.reaped_at = None
    tx.flush()
    return Renewal(renewed=True, was_reaped=was_reaped)


def stop_server(tx: Transaction, server_id: str, at: datetime | None = None) -> None:
    """A clean shutdown: the lease ends now, and nobody needs to reap it."""
    moment = _moment(at)
    tx.execute(update(SessionServer).where(SessionServer.id == server_id)
               .values(stopped_at=moment, lease_expires_at=moment))


def get_server(tx: Transaction, server_id: str) -> SessionServer | None:
    return tx.get(SessionServer, server_id)


def list_servers(tx: Transaction) -> list[SessionServer]:
    return list(tx.scalars(select(SessionServer).order_by(SessionServer.id)))


def lease_alive(server: SessionServer, at: datetime | None = None) -> bool:
    return server.stopped_at is None and require_utc(server.lease_expires_at,
                                                     "lease_expires_at") > _moment(at)


@dataclass(frozen=True)
class ReapedServer:
    server_id: str
    sessions: int
    episodes: int


def reap_expired_servers(tx: Transaction, *, reason: str, at: datetime | None = None
                         ) -> list[ReapedServer]:
    """Interrupt what every server whose lease ran out left live. Each dead server is claimed by
    a conditional update first, so when several servers reap at once exactly one does it."""
    moment = _moment(at)
    expired = list(tx.scalars(select(SessionServer.id).where(
        SessionServer.lease_expires_at < moment, SessionServer.stopped_at.is_(None),
        SessionServer.reaped_at.is_(None))))
    reaped = []
    for server_id in expired:
        claimed = tx.execute(
            update(SessionServer)
            .where(SessionServer.id == server_id, SessionServer.reaped_at.is_(None),
                   SessionServer.lease_expires_at < moment)
            .values(reaped_at=moment))
        if claimed.rowcount != 1:  # type: ignore[attr-defined]
            continue  # another server got there first, or it came back
        left = mark_unfinished_interrupted(tx, reason=reason, at=moment, servers=[server_id])
        reaped.append(ReapedServer(server_id, len(left.sessions), len(left.episodes)))
    return reaped
