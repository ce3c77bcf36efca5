"""A real `tandem serve` in a subprocess on 127.0.0.1, for tests that go through real sockets.

Usable from any test package: ``from tests.server.live_server import LiveServer``. REST calls
carry the admin key the server's first start wrote (`ServerProcess.auth_headers`): the one
fixture key of every test that is not about keys.
"""

from __future__ import annotations

import httpx

from server.launcher import ServerProcess

LiveServer = ServerProcess


def api_client(server: LiveServer, *, timeout: float = 60) -> httpx.Client:
    """An httpx client on the server's base URL with its admin key."""
    return httpx.Client(base_url=server.base_url, timeout=timeout, trust_env=False,
                        headers=server.auth_headers)


def create_session(server: LiveServer, *, start: bool = True, **body: object) -> dict:
    """POST /api/v1/sessions (default task pick_place), optionally start it; the created body."""
    payload = {"task": "pick_place", **body}
    with api_client(server, timeout=180) as client:
        response = client.post("/api/v1/sessions", json=payload)
        response.raise_for_status()
        created = response.json()
        if start:
            client.post(f"/api/v1/sessions/{created['id']}/start").raise_for_status()
    return created


def end_session(server: LiveServer, session_id: str) -> dict:
    with api_client(server) as client:
        response = client.post(f"/api/v1/sessions/{session_id}/end")
        return response.json()
