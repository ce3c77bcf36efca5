"""Where session lifecycle, episodes and events are indexed beyond the server's memory.

`LiveSession` keeps what the REST API shows while the server runs; a `Journal` makes it durable.
`MemoryJournal` is the embedded no-database choice; `server.sessions.db_journal` writes to the
storage database. Journal calls come from the event loop and must return at once: an
implementation that does I/O hands it to a thread of its own.
"""

from __future__ import annotations

import uuid
from typing import TYPE_CHECKING, Protocol

if TYPE_CHECKING:
    from server.api.schemas import SessionCreate
    from server.sessions.session import EpisodeInfo, LiveSession
    from server.worker.events import SessionEvent


class Journal(Protocol):
    async def register(self, request: SessionCreate) -> str:
        """Reserve the new session's id (the database assigns it when there is one)."""
        ...

    def session_created(self, session: LiveSession) -> None: ...
    def session_status(self, session: LiveSession) -> None: ...
    def session_failed(self, session: LiveSession, reason: str) -> None: ...
    def episode_started(self, session: LiveSession, episode: EpisodeInfo) -> None: ...
    def episode_ended(self, session: LiveSession, episode: EpisodeInfo) -> None: ...
    def event(self, session: LiveSession, event: SessionEvent) -> None: ...
    def close(self) -> None: ...


class MemoryJournal:
    """Keeps nothing beyond what `LiveSession` holds: sessions last as long as the process."""

    async def register(self, request: SessionCreate) -> str:
        return uuid.uuid4().hex

    def session_created(self, session: LiveSession) -> None:
        pass

    def session_status(self, session: LiveSession) -> None:
        pass

    def session_failed(self, session: LiveSession, reason: str) -> None:
        pass

    def episode_started(self, session: LiveSession, episode: EpisodeInfo) -> None:
        pass

    def episode_ended(self, session: LiveSession, episode: EpisodeInfo) -> None:
        pass

    def event(self, session: LiveSession, event: SessionEvent) -> None:
        pass

    def close(self) -> None:
        pass
