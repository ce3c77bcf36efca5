"""The ``servers`` table (migration 0011): every `tandem serve` sharing the database.

A session lives in a worker process of the server that created it (``sessions.server_id``).
Each server renews a lease here; when a lease runs out (the server died, or lost the database
for longer than the lease), any other server marks the dead one's live sessions and running
episodes ``interrupted`` (`storage.db.servers.reap_expired_servers`). A server's id is stable
across its restarts (kept in its data directory), so on restart it reconciles its own sessions
from its own disk and leaves the other servers' alone.
"""

from __future__ import annotations

from datetime import datetime

from sqlalchemy import String
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base
from storage.db.types import utc_now

SERVER_ID_LENGTH = 64


class SessionServer(Base):
    __tablename__ = "servers"

    id: Mapped[str] = mapped_column(String(SERVER_ID_LENGTH), primary_key=True)
    public_url: Mapped[str | None] = mapped_column(String(512))
    """Where clients reach this server (its operator WebSockets, forwarded control calls)."""
    started_at: Mapped[datetime] = mapped_column(default=utc_now)
    renewed_at: Mapped[datetime] = mapped_column(default=utc_now)
    lease_expires_at: Mapped[datetime] = mapped_column(index=True)
    stopped_at: Mapped[datetime | None]
    """Set by a clean shutdown (its sessions were ended by the server itself)."""
    reaped_at: Mapped[datetime | None]
    """When another server found the lease expired and interrupted this one's sessions."""
