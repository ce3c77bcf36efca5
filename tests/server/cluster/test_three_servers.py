"""Three `tandem serve` processes on one PostgreSQL and one S3 store, on loopback: every
server lists every session, a control call reaches the owner, a SIGKILLed server's sessions are
interrupted by the others within the lease, and it rebuilds them from its disk when it returns.
"""

from __future__ import annotations

import asyncio
import secrets
import signal
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from protocol import CloseCode
from server.launcher import ServerProcess
from tests.fixtures.postgres import PostgresServer
from tests.server.operator_socket import OperatorSocket

# Short for the test, long enough for a loaded 2-core machine's stalls. 6 s was not: in 4 of 7
# runs a live server lost its lease (c, the last to start, within seconds of its session
# starting while three servers and their workers started at once; once a or b, after c's kill),
# and the test found a session interrupted or ended that should have run on.
LEASE_S = 12.0
RENEW_S = 1.0
REAP_DEADLINE_S = LEASE_S + RENEW_S + 10.0  # + a loaded machine's slack


@pytest.fixture
def cluster(postgres_server: PostgresServer, s3_endpoint: str, tmp_path: Path
            ) -> Iterator[list[ServerProcess]]:
    database_url = postgres_server.create_database()
    bucket = f"tandem-{uuid.uuid4().hex[:10]}"
    env = {
        "TANDEM_DATABASE_URL": database_url,
        "TANDEM_OBJECT_STORE_URL": f"s3://{bucket}?endpoint_url={s3_endpoint}&create_bucket=true",
        "TANDEM_SECRET": secrets.token_hex(32),
        "TANDEM_LEASE_S": str(LEASE_S),
        "TANDEM_LEASE_RENEW_S": str(RENEW_S),
        "TANDEM_RECORD_POINTS": "0",
        "TANDEM_RETRAIN__SCHEDULER": "false",
    }
    servers = [ServerProcess(tmp_path / name, {**env, "TANDEM_SERVER_ID": name})
               for name in ("a", "b", "c")]
    try:
        servers[0].start()  # first: it makes the admin key the others share
        for server in servers[1:]:
            server.start()
        yield servers
    finally:
        for server in servers:
            server.stop()
        postgres_server.drop_database(database_url)


def _client(server: ServerProcess, key: str) -> httpx.Client:
    return httpx.Client(base_url=server.base_url, timeout=180, trust_env=False,
                        headers={"Authorization": f"Bearer {key}"})


def _wait(predicate, timeout_s: float, what: str) -> None:  # type: ignore[no-untyped-def]
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.25)
    pytest.fail(f"not within {timeout_s:.0f} s: {what}")


@pytest.mark.slow
def test_three_servers_share_one_database_and_store(cluster: list[ServerProcess]) -> None:
    a, b, c = cluster
    key = a.api_key
    assert key is not None and b.api_key is None  # one key set, in the shared database
    clients = {name: _client(server, key) for name, server in zip("abc", cluster, strict=True)}
    sessions = {}
    for name, client in clients.items():  # a session on each server, all running at once
        created = client.post("/api/v1/sessions", json={"task": "pick_place", "mode": "teleop"})
        assert created.status_code == 201, created.text
        body = created.json()
        assert body["server_id"] == name
        port = {"a": a.port, "b": b.port, "c": c.port}[name]
        assert body["websocket_url"] == (f"ws://127.0.0.1:{port}/api/v1/sessions/"
                                         f"{body['id']}/operator")
        assert client.post(f"/api/v1/sessions/{body['id']}/start").status_code == 200
        sessions[name] = body["id"]

    # Every server lists and shows every session.
    for client in clients.values():
        listed = {item["id"] for item in client.get("/api/v1/sessions",
                                                    params={"limit": 50}).json()["items"]}
        assert set(sessions.values()) <= listed
        for session_id in sessions.values():
            assert client.get(f"/api/v1/sessions/{session_id}").status_code == 200

    # A control call sent to a server that does not run the session is forwarded to its owner.
    reset = clients["b"].post(f"/api/v1/sessions/{sessions['a']}/reset", json={"seed": 7})
    assert reset.status_code == 200, reset.text
    assert reset.headers["x-tandem-forwarded-by"] == "b"
    assert reset.json()["episodes"][-1]["seed"] == 7
    _wait(lambda: clients["a"].get(f"/api/v1/sessions/{sessions['a']}").json()
          ["episodes"][-1]["seed"] == 7, 30, "the owner ran the forwarded reset")

    # An operator who connects to the wrong server is told where the session runs.
    async def wrong_server() -> tuple[int, str]:
        operator = await OperatorSocket.open(b.ws_url, sessions["a"])
        code, messages = await operator.closed()
        return code, messages[0].message

    code, message = asyncio.run(wrong_server())
    assert code == CloseCode.SESSION_NOT_FOUND
    assert f"runs on server a: connect to ws://127.0.0.1:{a.port}/api/v1/sessions/" in message

    # Let c's episode record steps first (its index row comes a moment after the start).
    _wait(lambda: (clients["c"].get(f"/api/v1/sessions/{sessions['c']}").json()
                   .get("episodes") or [{}])[-1].get("steps", 0) > 0, 30,
          "server c's session records steps")
    # Kill server c outright: a and b mark its session interrupted within the lease.
    assert c.process is not None
    c.process.send_signal(signal.SIGKILL)
    c.process.wait(timeout=30)
    killed_at = time.monotonic()

    def interrupted() -> bool:
        detail = clients["a"].get(f"/api/v1/sessions/{sessions['c']}").json()
        return bool(detail["status"] == "interrupted")

    _wait(interrupted, REAP_DEADLINE_S, "server c's session marked interrupted")
    detail = clients["b"].get(f"/api/v1/sessions/{sessions['c']}").json()
    assert detail["status"] == "interrupted"
    assert time.monotonic() - killed_at < REAP_DEADLINE_S
    refused = clients["a"].post(f"/api/v1/sessions/{sessions['c']}/pause")
    assert refused.status_code == 409, refused.text
    # The other servers' sessions run on.
    for name in "ab":
        assert clients[name].get(f"/api/v1/sessions/{sessions[name]}").json()["status"] in (
            "running", "ready", "paused")

    # c returns: it rebuilds its episode from the recording on its own disk and publishes it.
    assert detail["failure"] == "server_lost"
    c.start()
    detail = clients["a"].get(f"/api/v1/sessions/{sessions['c']}").json()
    assert detail["status"] == "interrupted", detail
    (episode,) = detail["episodes"]
    assert episode["status"] == "interrupted"
    assert episode["steps"] > 0, episode  # the steps its worker recorded before the kill
    for client in clients.values():
        client.close()
