"""`tandem serve` itself: it refuses to start weak or exposed, announces where the first admin
key is (never the key), and its access log carries no credential from a URL."""

from __future__ import annotations

import asyncio
import contextlib
from pathlib import Path

import httpx
import pytest
import websockets

from protocol.vocabulary import Role
from server.auth.keyring import KeyRing
from server.auth.secret import server_secret
from server.errors import ServerError
from server.launcher import ServerProcess
from server.settings import TandemSettings
from storage.db import Database, upgrade_database

LEAKS = ("S3cretQueryToken", "S3cretApiKey", "S3cretResume", "S3cretSocketToken")


def test_a_weak_secret_refuses_to_start(tmp_path: Path) -> None:
    with pytest.raises(ServerError, match="too weak") as refused:
        ServerProcess(tmp_path, env={"TANDEM_SECRET": "changeme"}).start()
    assert "refusing to start" in str(refused.value)


def test_an_exposed_bind_without_an_active_key_refuses_to_start(tmp_path: Path) -> None:
    config = TandemSettings(data_dir=tmp_path)
    assert config.database_url is not None
    upgrade_database(config.database_url)
    with Database.open(config.database_url) as database:  # keys existed, all are revoked
        ring = KeyRing(database, server_secret(config))
        ring.revoke(ring.issue("admin", Role.ADMIN).row.id)
    with pytest.raises(ServerError, match="non-loopback address, with no active API key"):
        ServerProcess(tmp_path, env={"TANDEM_HOST": "0.0.0.0"}).start()


def test_the_log_says_where_the_key_is_and_no_url_credential(tmp_path: Path) -> None:
    server = ServerProcess(tmp_path, log_level="info")
    with server.running():
        key = server.api_key
        assert key is not None
        with httpx.Client(base_url=server.base_url, trust_env=False, timeout=30) as client:
            client.get("/healthz", params={"token": LEAKS[0]})
            client.get("/web/", params={"session": "x", "api_key": LEAKS[1],
                                        "resume_token": LEAKS[2]})
            client.get("/api/v1/sessions", params={"token": LEAKS[0]},
                       headers={"Authorization": f"Bearer {key}"})

        async def knock() -> None:
            url = (f"{server.ws_url}/api/v1/sessions/00000000-0000-4000-8000-000000000000/"
                   f"operator?token={LEAKS[3]}")
            with contextlib.suppress(websockets.WebSocketException, OSError):
                async with websockets.connect(url, open_timeout=10) as ws:
                    await asyncio.wait_for(ws.recv(), 10)

        asyncio.run(knock())
    log = server.log()
    assert "[redacted]" in log and "GET /healthz?token=[redacted]" in log
    assert [leak for leak in LEAKS if leak in log] == []
    assert str(tmp_path / "admin.key") in log
    assert key not in log and key.split("_", 2)[2] not in log
