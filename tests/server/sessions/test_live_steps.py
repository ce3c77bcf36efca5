"""While an episode runs, the session detail shows its live step count (not 0 until it ends)."""

from __future__ import annotations

import asyncio

from tests.server.live_server import LiveServer, api_client, create_session, end_session
from tests.server.operator_socket import OperatorSocket


def test_the_running_episode_shows_its_steps(live_server: LiveServer) -> None:
    created = create_session(live_server)
    session_id = created["id"]

    async def drive() -> int:
        operator = await OperatorSocket.join(live_server.ws_url, session_id,
                                             created["operator_token"])
        state = None
        for i in range(200):
            await operator.controller([0.0, 0.001 * i, 0.0], grip=1.0)
            state = await operator.state()
            if state.step >= 60:
                break
            await asyncio.sleep(0.03)
        assert state is not None and state.step >= 60
        await asyncio.sleep(1.5)  # the worker reports its loop once a second
        with api_client(live_server, timeout=60) as api:
            detail = api.get(f"/api/v1/sessions/{session_id}").json()
        await operator.close()
        episode = detail["episodes"][-1]
        assert episode["status"] == "running"
        return int(episode["steps"])

    steps = asyncio.run(drive())
    assert steps >= 60  # at least what the operator saw before the report
    end_session(live_server, session_id)
