"""The operator socket's Origin allow-list through a real handshake: the server's own pages and
native clients (no Origin) get in, another site's page gets HTTP 403 before any hello."""

from __future__ import annotations

import asyncio

import pytest
import websockets

from tests.server.live_server import LiveServer
from tests.server.operator_socket import OperatorSocket


def join(server: LiveServer, session: dict, origin: str | None) -> OperatorSocket:
    headers = {} if origin is None else {"Origin": origin}
    return asyncio.run(_join(server, session, headers))


async def _join(server: LiveServer, session: dict, headers: dict[str, str]) -> OperatorSocket:
    operator = await OperatorSocket.join(server.ws_url, session["id"], session["operator_token"],
                                         headers=headers)
    await operator.close()
    return operator


@pytest.mark.parametrize("origin", [None, "same"])
def test_own_pages_and_native_clients_are_admitted(live_server: LiveServer, session: dict,
                                                   origin: str | None) -> None:
    own = live_server.base_url if origin == "same" else None
    assert join(live_server, session, own).welcome.type == "welcome"


@pytest.mark.parametrize("origin", ["http://evil.example", "null",
                                    "http://127.0.0.1:1"])  # another port: another origin
def test_other_origins_are_refused_at_the_handshake(live_server: LiveServer, session: dict,
                                                    origin: str) -> None:
    with pytest.raises(websockets.InvalidStatus) as refused:
        join(live_server, session, origin)
    assert refused.value.response.status_code == 403
    assert "Origin" in live_server.log() and origin in live_server.log()
