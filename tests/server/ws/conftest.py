"""One live session per test module of the operator-socket tests (on the shared live server)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from tests.server.live_server import LiveServer, create_session, end_session


@pytest.fixture(scope="module")
def session(live_server: LiveServer) -> Iterator[dict]:
    created = create_session(live_server)
    yield created
    end_session(live_server, created["id"])
