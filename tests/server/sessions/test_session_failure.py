"""A worker killed with SIGKILL: the session fails, the operator is told, data is kept, the
server stays up."""

from __future__ import annotations

import asyncio
import os
import signal

from protocol import CloseCode
from tests.server.live_server import LiveServer, api_client, create_session
from tests.server.operator_socket import OperatorSocket


def test_killed_worker_fails_its_session_and_nothing_else(live_server: LiveServer) -> None:
    created = create_session(live_server)
    session_id = created["id"]
    api = api_client(live_server, timeout=60)

    async def scenario() -> tuple[int | None, list, int]:
        operator = await OperatorSocket.join(live_server.ws_url, session_id,
                                             created["operator_token"])
        for i in range(20):  # drive a little, so the episode has recorded steps
            await operator.controller([0.0, 0.001 * i, 0.0], grip=1.0)
            await asyncio.sleep(0.05)
        seen = await operator.wait_for(lambda m: m.type == "state" and m.step >= 20)
        pid = api.get(f"/api/v1/sessions/{session_id}").json()["worker"]["pid"]
        os.kill(pid, signal.SIGKILL)
        code, messages = await operator.closed(timeout=30)
        states = [m for m in messages if m.type == "state"]
        return code, messages, max([seen.step] + [m.step for m in states])

    code, messages, last_seen = asyncio.run(scenario())
    assert code == CloseCode.SESSION_FAILED
    errors = [m for m in messages if m.type == "error"]
    assert errors and errors[-1].code == "session_failed" and errors[-1].fatal

    assert api.get("/healthz").json()["status"] == "ok"
    detail = api.get(f"/api/v1/sessions/{session_id}").json()
    assert detail["status"] == "failed"
    assert "-9" in detail["failure"] and detail["worker"]["alive"] is False
    assert detail["episodes"][-1]["status"] == "interrupted"
    for action in ("start", "reset"):
        assert api.post(f"/api/v1/sessions/{session_id}/{action}").status_code == 409
    # What was recorded is kept: the crashed recording is recovered into a valid MCAP file.
    from storage.recording import read_recording_info

    recordings = live_server.data_dir / "recordings" / session_id
    deadline = asyncio.run(_wait_for(lambda: list(recordings.glob("*.mcap")), 30))
    info = read_recording_info(deadline[0])
    # The recorder flushes every 0.25 s: a kill costs at most that and what was queued, i.e. a
    # handful of 20 Hz steps of those the operator had been shown.
    assert info.step_count > 0 and last_seen - info.step_count <= 10, (
        f"operator saw step {last_seen}, the file kept {info.step_count} steps")
    # The index says the same: interrupted, with the steps the recovered file holds.
    indexed = asyncio.run(_wait_for(lambda: [
        e for e in api.get("/api/v1/episodes", params={"session_id": session_id}).json()["items"]
        if e["status"] == "interrupted" and e["steps"] == info.step_count], 30))
    assert indexed[0]["recording_key"].endswith(deadline[0].name)
    api.close()


async def _wait_for(probe, timeout: float):
    for _ in range(int(timeout / 0.2)):
        if result := probe():
            return result
        await asyncio.sleep(0.2)
    raise AssertionError("timed out")


def test_a_hung_worker_is_killed_and_its_session_failed(live_server: LiveServer) -> None:
    created = create_session(live_server)
    session_id = created["id"]
    with api_client(live_server, timeout=60) as api:
        pid = api.get(f"/api/v1/sessions/{session_id}").json()["worker"]["pid"]

        async def scenario() -> int | None:
            operator = await OperatorSocket.join(live_server.ws_url, session_id,
                                                 created["operator_token"])
            await operator.state()
            os.kill(pid, signal.SIGSTOP)  # alive, but its loop no longer runs
            code, _ = await operator.closed(timeout=60)
            return code

        assert asyncio.run(scenario()) == CloseCode.SESSION_FAILED
        detail = api.get(f"/api/v1/sessions/{session_id}").json()
        assert detail["status"] == "failed" and "stalled" in detail["failure"]
        assert api.get("/healthz").status_code == 200
