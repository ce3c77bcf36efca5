"""A real `tandem serve` in a subprocess on 127.0.0.1, for tests that go through real sockets.

Usable from any test package: ``from tests.server.live_server import LiveServer``. REST calls
carry the admin key the server's first start wrote (`ServerProcess.auth_headers`): the one
fixture key of every test that is not about keys.
"""

from __future__ import annotations

import time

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


def first_indexed_episode(client: httpx.Client, session_id: str, timeout: float = 30) -> dict:
    """The session's first episode as the index lists it once its recording is closed (the
    index follows the recording), or as it stands when ``timeout`` s have passed."""
    deadline = time.monotonic() + timeout
    while True:
        listed = client.get("/api/v1/episodes", params={"session_id": session_id}).json()["items"]
        if listed and listed[0].get("recording_key") or time.monotonic() > deadline:
            return listed[0]
        time.sleep(0.5)
