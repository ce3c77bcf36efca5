"""Two sessions at once, each with its own operator, each robot following only its operator."""

from __future__ import annotations

import asyncio

from tests.server.live_server import LiveServer, create_session, end_session
from tests.server.operator_socket import OperatorSocket


def test_two_sessions_run_side_by_side(live_server: LiveServer) -> None:
    async def create_both() -> list[dict]:
        return list(await asyncio.gather(
            asyncio.to_thread(create_session, live_server),
            asyncio.to_thread(create_session, live_server, task="insertion")))

    first, second = asyncio.run(create_both())

    async def scenario() -> None:
        a = await OperatorSocket.join(live_server.ws_url, first["id"], first["operator_token"])
        b = await OperatorSocket.join(live_server.ws_url, second["id"], second["operator_token"])
        start_a, start_b = (await a.state()).ee_pose.p, (await b.state()).ee_pose.p
        # Operator A moves up (tracking +y -> base +z); operator B streams but keeps still.
        for i in range(40):
            await a.controller([0.0, 0.0015 * i, 0.0], grip=1.0)
            await b.controller([0.0, 0.0, 0.0], grip=1.0)
            await asyncio.sleep(0.03)
        end_a = (await a.wait_for(lambda m: m.type == "state" and m.echo_seq == a.seq)).ee_pose.p
        end_b = (await b.wait_for(lambda m: m.type == "state" and m.echo_seq == b.seq)).ee_pose.p
        assert end_a[2] - start_a[2] > 0.03
        assert abs(end_b[2] - start_b[2]) < 0.01
        await a.close()
        await b.close()

    try:
        asyncio.run(scenario())
    finally:
        end_session(live_server, first["id"])
        end_session(live_server, second["id"])
