"""A real `tandem serve` in a subprocess on 127.0.0.1, for tests that go through real sockets.

Usable from any test package: ``from tests.server.live_server import LiveServer``.
"""

from __future__ import annotations

import httpx

from server.launcher import ServerProcess

LiveServer = ServerProcess


def create_session(server: LiveServer, *, start: bool = True, **body: object) -> dict:
    """POST /api/v1/sessions (default task pick_place), optionally start it; the created body."""
    payload = {"task": "pick_place", **body}
    with httpx.Client(base_url=server.base_url, timeout=180) as client:
        response = client.post("/api/v1/sessions", json=payload)
        response.raise_for_status()
        created = response.json()
        if start:
            client.post(f"/api/v1/sessions/{created['id']}/start").raise_for_status()
    return created


def end_session(server: LiveServer, session_id: str) -> dict:
    with httpx.Client(base_url=server.base_url, timeout=60) as client:
        response = client.post(f"/api/v1/sessions/{session_id}/end")
        return response.json()
