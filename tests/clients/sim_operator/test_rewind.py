"""The simulated operator's rewind through a real server: it goes back in a teleop episode it
is streaming into and follows the branch the server starts; a moment the server does not hold
is an `EpisodeRunError` carrying the server's valid range."""

from __future__ import annotations

import asyncio

import httpx
import numpy as np
import pytest

from clients.session import SessionClient
from clients.session.credentials import auth_headers
from clients.sim_operator.alignment import TrackingAlignment
from clients.sim_operator.devices import make_device
from clients.sim_operator.errors import EpisodeRunError
from clients.sim_operator.runtime import OperatorRuntime
from clients.sim_operator.skill import EXPERT

OPENXR_TO_ROBOT = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


async def _rewind_twice(server: str, session: dict) -> tuple[int, int, str, dict]:
    async with SessionClient(server, session["id"], session["operator_token"]) as client:
        rng = np.random.default_rng(0)
        runtime = OperatorRuntime(client, make_device("controller", rng), EXPERT,
                                  TrackingAlignment(OPENXR_TO_ROBOT, 1.0), rng, rate_hz=30.0)
        stream = asyncio.create_task(runtime.run())
        try:
            while client.state is None or client.state.step < 30:
                await runtime.tick()
            before = client.state.episode
            branch = await runtime.rewind(0.5)
            event = await client.next_event(timeout=10)
            while event.kind != "episode_start":
                event = await client.next_event(timeout=10)
            with pytest.raises(EpisodeRunError) as refused:
                await runtime.rewind(120.0)
        finally:
            stream.cancel()
    assert before is not None
    return before, branch, str(refused.value), dict(event.data)


@pytest.mark.slow
def test_the_simulated_operator_rewinds_and_hears_a_refusal(tandem_server: str) -> None:
    api = httpx.Client(base_url=f"{tandem_server}/api/v1", timeout=120.0, trust_env=False,
                       headers=auth_headers(None))
    created = api.post("/sessions", json={"task": "pick_place", "robot": "panda", "seed": 2})
    assert created.status_code == 201, created.text
    session = created.json()
    try:
        assert api.post(f"/sessions/{session['id']}/start").status_code == 200
        before, branch, refused, started = asyncio.run(
            asyncio.wait_for(_rewind_twice(tandem_server, session), timeout=120))
        assert branch == before + 1
        assert started["rewound_from"]["episode"] == before
        assert "rewind_refused" in refused and "valid range" in refused
        episodes = api.get(f"/sessions/{session['id']}").json()["episodes"]
        assert [e["status"] for e in episodes] == ["rewound", "running"]
        assert episodes[1]["rewound_from"]["step"] == episodes[0]["steps"] - 10
    finally:
        api.post(f"/sessions/{session['id']}/end")
