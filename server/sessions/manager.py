"""All sessions of this server: create, look up, list, drive their lifecycle, shut down."""

from __future__ import annotations

import asyncio
import logging
import time
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from protocol.vocabulary import SessionStatus
from server.api.schemas import SessionCreate
from server.errors import CapacityExceeded, InvalidSessionState, ServerError, SessionNotFound
from server.policies.resolver import SessionPolicies
from server.sessions.journal import Journal, MemoryJournal
from server.sessions.session import LiveSession
from server.settings import TandemSettings

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SessionQuery:
    """List filters; every field is optional and they combine with AND."""

    status: SessionStatus | None = None
    task: str | None = None
    robot: str | None = None
    mode: str | None = None
    operator: str | None = None
    created_after: datetime | None = None
    """Inclusive, as ``created_before`` is exclusive."""
    created_before: datetime | None = None
    after: tuple[datetime, str] | None = None
    """A cursor's position: only sessions after it newest first, i.e. created before it (ties:
    a smaller id)."""
    limit: int = 50
    offset: int = 0

    def admits(self, created_at: datetime, session_id: str) -> bool:
        """Whether a session created then, with this id, passes the time window and cursor."""
        return (self.created_after is None or created_at >= self.created_after) \
            and (self.created_before is None or created_at < self.created_before) \
            and (self.after is None or (created_at, session_id) < self.after)


class SessionManager:
    def __init__(self, settings: TandemSettings, journal: Journal | None = None) -> None:
        self.settings = settings
        self.journal: Journal = journal or MemoryJournal()
        self._sessions: dict[str, LiveSession] = {}
        self._creating = 0

    # ------------------------------------------------------------------ lookup

    def get(self, session_id: str) -> LiveSession:
        try:
            return self._sessions[session_id]
        except KeyError:
            raise SessionNotFound(f"no session {session_id!r}") from None

    def find(self, session_id: str) -> LiveSession | None:
        return self._sessions.get(session_id)

    @property
    def known_ids(self) -> frozenset[str]:
        """Ids of every session this process created, live or not (their state is in memory)."""
        return frozenset(self._sessions)

    def matching(self, query: SessionQuery) -> list[LiveSession]:
        """Every session of this process that matches `query` (limit/offset ignored), newest
        first."""
        return [
            s for s in reversed(self._sessions.values())
            if (query.status is None or s.status == query.status)
            and (query.task is None or s.task == query.task)
            and (query.robot is None or s.robot == query.robot)
            and (query.mode is None or s.mode == query.mode)
            and (query.operator is None or s.operator == query.operator)
            and query.admits(s.created_at, s.id)
        ]

    def list(self, query: SessionQuery) -> tuple[list[LiveSession], int]:
        """This process's sessions, newest first, paged (`server.sessions.history` adds the
        sessions of earlier runs)."""
        matches = self.matching(query)
        return matches[query.offset:query.offset + query.limit], len(matches)

    @property
    def live_count(self) -> int:
        return sum(1 for s in self._sessions.values() if s.live)

    # ------------------------------------------------------------------ lifecycle

    async def create(self, request: SessionCreate, policies: SessionPolicies | None = None
                     ) -> LiveSession:
        """Register and spawn a session; `policies` are the checkpoints it runs (resolved by
        the caller, see `server.policies.PolicyResolver`)."""
        if self.live_count + self._creating >= self.settings.max_live_sessions:
            raise CapacityExceeded(
                f"{self.live_count} live sessions already run (TANDEM_MAX_LIVE_SESSIONS="
                f"{self.settings.max_live_sessions}); end one first"
            )
        self._creating += 1  # counted while the id is reserved, so parallel creates obey the cap
        try:
            session_id = await self.journal.register(request)
        finally:
            self._creating -= 1
        session = LiveSession(session_id, request, self.settings, self.journal, policies)
        self._sessions[session.id] = session
        session.spawn()
        log.info("session %s created (%s/%s/%s), worker pid %s", session.id, session.task,
                 session.robot, session.mode, session.worker.pid)
        return session

    async def start(self, session_id: str) -> LiveSession:
        session = self.get(session_id)
        async with session.lock:
            if session.status in (SessionStatus.RUNNING,):
                return session
            if session.status == SessionStatus.STARTING:
                await session.wait_ready()
            if session.status == SessionStatus.READY:
                await session.command("start")
            elif session.status == SessionStatus.PAUSED:
                await session.command("resume")
            else:
                raise InvalidSessionState(f"session {session_id} is {session.status.value}; "
                                          "only a ready or paused session can start")
            session.set_status(SessionStatus.RUNNING)
            return session

    async def pause(self, session_id: str) -> LiveSession:
        session = self.get(session_id)
        async with session.lock:
            if session.status == SessionStatus.PAUSED:
                return session
            if session.status != SessionStatus.RUNNING:
                raise InvalidSessionState(f"session {session_id} is {session.status.value}; "
                                          "only a running session can pause")
            await session.command("pause")
            session.set_status(SessionStatus.PAUSED)
            return session

    async def reset(self, session_id: str, seed: int | None = None,
                    options: dict[str, Any] | None = None) -> LiveSession:
        """`options`: env reset options of the next episode (see `server.task_objects`)."""
        session = self.get(session_id)
        async with session.lock:
            if session.status not in (SessionStatus.RUNNING, SessionStatus.PAUSED):
                raise InvalidSessionState(f"session {session_id} is {session.status.value}; "
                                          "only a running or paused session can reset")
            await session.command("reset", seed=seed, options=options or None)
            return session

    async def rewind(self, session_id: str, seconds: float, episode: int | None = None
                     ) -> LiveSession:
        """Rewind the current episode `seconds` back (`RewindRefused` with the valid range for
        a moment its worker does not hold); a new episode continues from there."""
        session = self.get(session_id)
        async with session.lock:
            if session.status not in (SessionStatus.RUNNING, SessionStatus.PAUSED):
                raise InvalidSessionState(f"session {session_id} is {session.status.value}; "
                                          "only a running or paused session can rewind")
            await session.command("rewind", seconds=seconds, episode=episode)
            return session

    async def end(self, session_id: str) -> LiveSession:
        session = self.get(session_id)
        async with session.lock:
            await session.end()
            return session

    async def end_all(self) -> None:
        """End every live session (this server was given up for dead: `server.cluster.lease`)."""
        for session in [s for s in self._sessions.values() if s.live]:
            try:
                await self.end(session.id)
            except ServerError:  # it ended meanwhile, or its worker is gone: nothing to end
                log.warning("session %s: could not be ended", session.id)

    async def watch(self, interval_s: float = 1.0) -> None:
        """Run forever: kill workers that stopped talking (see `LiveSession.check_stalled`)."""
        while True:
            await asyncio.sleep(interval_s)
            now = time.monotonic()
            for session in list(self._sessions.values()):
                session.check_stalled(now)

    async def shutdown(self) -> None:
        """End every live session (workers close their recordings) before the server exits."""
        live = [s for s in self._sessions.values() if s.live]
        await asyncio.gather(*(s.end() for s in live), return_exceptions=True)
        self.journal.close()
