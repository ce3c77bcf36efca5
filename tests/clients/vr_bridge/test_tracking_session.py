"""A hand that leaves the Vision Pro's view reaches a real server as tracking lost, and the robot
holds: the bridge's own source and loop, a real `tandem serve`, socket and session worker.

How soon is a figure against a 200 ms target, printed here and recorded in docs/benchmarks.md
("VR bridge: a lost hand to a hold"); the test holds each vanishing to 1 s, so that the hold
comes from the bridge's tracking-lost path (a stale-input or no-input timeout would say another
trigger) without judging a loaded 2-core machine's scheduling."""

from __future__ import annotations

import asyncio
import statistics
import time

import httpx
import pytest

from clients.session import SessionClient
from clients.session.credentials import auth_headers
from clients.vr_bridge.avp_source import AvpStreamSource
from clients.vr_bridge.runtime import stream_hands
from clients.vr_bridge.sender import MessageSender
from tests.clients.vr_bridge.synthetic import TrackingStreamerFeed

TARGET_S = 0.2  # the target the printed figures are compared with
BOUND_S = 1.0  # what a test can hold on a loaded machine
TRIALS = 3


async def _time_to_tracking_lost(url: str, session_id: str, token: str) -> tuple[float, str]:
    feed = TrackingStreamerFeed(time.monotonic, vanishes_at=1e9)
    source = AvpStreamSource("127.0.0.1")
    source.attach(feed)
    async with SessionClient(url, session_id, token) as client:
        await client.send_device("vr_hand", frame="y_up", handedness="right",
                                 model=source.model, rate_hz=60.0)
        stop = False
        streaming = asyncio.create_task(stream_hands(
            source, MessageSender(client), rate_hz=60.0, should_stop=lambda: stop))
        try:
            deadline = time.monotonic() + 60
            while (client.state is None or client.state.control.source.value != "human"):
                assert time.monotonic() < deadline, client.state
                await asyncio.sleep(0.005)
            await asyncio.sleep(0.5)  # driving for a while, then the hand leaves the view
            vanished = time.monotonic()
            feed.vanishes_at = vanished - feed.start
            while client.state.control.trigger != "failure:tracking_lost":
                assert time.monotonic() - vanished < 5, client.state.control
                await asyncio.sleep(0.002)
            return time.monotonic() - vanished, client.state.control.source.value
        finally:
            stop = True
            await streaming


@pytest.mark.slow
def test_a_vanished_hand_holds_the_robot_as_tracking_lost(tandem_server: str) -> None:
    """Three vanishings, each in a session of its own; each holds the robot as tracking lost."""
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=180.0, trust_env=False,
                       headers=auth_headers(None))
    latencies = []
    for _ in range(TRIALS):
        created = api.post("/sessions", json={"task": "pick_place", "robot": "panda"}).json()
        session_id, token = created["id"], created["operator_token"]
        try:
            api.post(f"/sessions/{session_id}/start").raise_for_status()
            latency, source = asyncio.run(_time_to_tracking_lost(tandem_server, session_id,
                                                                 token))
        finally:
            api.post(f"/sessions/{session_id}/end")
        assert source == "hold", source
        latencies.append(latency)
    # Measured where the operator sees it (the state message), which bounds the server's view.
    print("tracking lost after " + ", ".join(f"{x * 1000:.0f}" for x in latencies)
          + f" ms (median {statistics.median(latencies) * 1000:.0f} ms; target "
          f"{TARGET_S * 1000:.0f} ms)")
    assert max(latencies) < BOUND_S, latencies
