"""SessionManager in-process: the live-session cap, and lookups of unknown ids."""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from server.api.schemas import SessionCreate, SessionStatus
from server.errors import CapacityExceeded, SessionNotFound
from server.sessions.manager import SessionManager, SessionQuery
from server.settings import TandemSettings


def test_the_live_session_cap_is_enforced_and_freed_by_end(tmp_path: Path) -> None:
    settings = TandemSettings(data_dir=tmp_path, max_live_sessions=1, record=False)

    async def scenario() -> None:
        manager = SessionManager(settings)
        first = await manager.create(SessionCreate(task="pick_place"))
        with pytest.raises(CapacityExceeded, match="TANDEM_MAX_LIVE_SESSIONS=1"):
            await manager.create(SessionCreate(task="stack"))
        await manager.end(first.id)
        assert first.status == SessionStatus.ENDED and not first.worker.alive
        second = await manager.create(SessionCreate(task="stack"))
        items, total = manager.list(SessionQuery(task="stack"))
        assert [s.id for s in items] == [second.id] and total == 1
        await manager.shutdown()
        assert second.status == SessionStatus.ENDED

    asyncio.run(scenario())


def test_unknown_ids_raise_session_not_found(tmp_path: Path) -> None:
    manager = SessionManager(TandemSettings(data_dir=tmp_path))
    with pytest.raises(SessionNotFound, match="no session 'nope'"):
        manager.get("nope")
    assert manager.find("nope") is None
