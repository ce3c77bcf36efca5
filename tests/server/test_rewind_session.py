"""Rewind through a real `tandem serve`: an autonomy session (the task policy registered as
``task_pick_place@1``) is rewound over REST and through the client library. Each rewind ends
the episode ``rewound`` and starts a linked branch from the recorded state of the step it went
back to, in the operator's hands (``takeover:rewind``); the abandoned branches stay in the
recordings and the index, linked, and are left out of the default listing (what training reads
and exports take). A moment the session does not hold is a 422 naming the valid range."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from clients.session import SessionClient
from protocol import Event, State
from protocol.vocabulary import EventKind
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint
from server.worker.autonomy.budget import store_threshold
from storage.recording.reader import iter_steps, read_events, read_meta
from tests.server.live_server import LiveServer, api_client, create_session, end_session

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("tandem-rewind"),
                      {"TANDEM_RECORD_POINTS": "0", "TANDEM_REWIND_BUFFER_S": "5"})
    with live.running():
        yield live


async def _state(client: SessionClient, predicate: Any, timeout: float = 30.0) -> State:
    deadline = time.monotonic() + timeout
    while True:
        state = await client.next_state(timeout=max(0.1, deadline - time.monotonic()))
        if predicate(state):
            return state
        if time.monotonic() > deadline:
            raise TimeoutError("no such state")


async def _event(client: SessionClient, kind: str, timeout: float = 30.0) -> Event:
    deadline = time.monotonic() + timeout
    while True:
        event = await client.next_event(timeout=max(0.1, deadline - time.monotonic()))
        if event.kind == kind:
            return event


async def _drive(server: LiveServer, created: dict, http: httpx.Client) -> dict[str, Any]:
    seen: dict[str, Any] = {}
    session_id = created["id"]
    url = f"/api/v1/sessions/{session_id}/rewind"
    async with SessionClient(server.base_url, session_id, created["operator_token"]) as client:
        await client.send_device("controller", frame="y_up", model="test")
        await _state(client, lambda s: s.control.source == "policy:task")
        await _state(client, lambda s: s.step >= 40)  # 2 s of the policy's episode

        # Over REST: 1 s back, restored from the recorded state of that step.
        answer = await asyncio.to_thread(http.post, url, json={"seconds": 1.0})
        assert answer.status_code == 200, answer.text
        seen["rest"] = answer.json()["episodes"]
        ended = await _event(client, EventKind.EPISODE_END)
        started = await _event(client, EventKind.EPISODE_START)
        seen["rest_events"] = (ended.episode, ended.data["outcome"], started.episode,
                               started.data["rewound_from"])
        control = await _event(client, EventKind.CONTROL)
        seen["branch_control"] = (control.data["source"], control.data["trigger"])
        # The branch is the operator's: their next clutched sample is applied as a correction.
        for i in range(12):
            await client.send_controller(([0.0, 0.003 * i, 0.0], [1.0, 0.0, 0.0, 0.0]),
                                         grip=1.0)
            state = await client.next_state()
        state = await _state(client, lambda s: s.control.source == "human:correction")
        seen["correction"] = (state.episode, state.control.source)

        # Moments the session does not hold.
        for name, body in (("far", {"seconds": 100.0}), ("other", {"seconds": 0.5, "episode": 0}),
                           ("zero", {"seconds": 0}), ("text", {"seconds": "1"}),
                           ("nan", {"seconds": "NaN"})):
            refused = await asyncio.to_thread(http.post, url, json=body)
            seen[name] = (refused.status_code, refused.json())

        # Through the client library's socket: back 0.5 s in the branch.
        await _state(client, lambda s: s.step >= 30)
        await client.rewind(0.5)
        ended = await _event(client, EventKind.EPISODE_END)
        started = await _event(client, EventKind.EPISODE_START)
        seen["socket_events"] = (ended.episode, ended.data["outcome"], started.episode,
                                 started.data["rewound_from"])
        seq = await client.rewind(60.0)  # more than the 5 s buffer holds
        deadline = time.monotonic() + 10
        while not any(e.ref_seq == seq for e in client.errors) and time.monotonic() < deadline:
            await client.next_state()
        seen["socket_refused"] = [(e.code, e.message) for e in client.errors if e.ref_seq == seq]
        await _state(client, lambda s: s.step >= 10)
    return seen


def _indexed(http: httpx.Client, session_id: str, count: int, **params: str) -> list[dict]:
    deadline = time.monotonic() + 30
    while True:
        items = http.get("/api/v1/episodes", params={"session_id": session_id, "limit": "50",
                                                     "sort": "started_at", **params}
                         ).json()["items"]
        if (len(items) >= count and all(i["recording_key"] for i in items)) \
                or time.monotonic() > deadline:
            return list(items)
        time.sleep(0.5)


def test_rewind_over_rest_and_the_client_library(server: LiveServer, task_checkpoint: Path,
                                                 tmp_path: Path) -> None:
    database, store = open_server_storage(f"sqlite:///{server.data_dir / 'tandem.db'}",
                                          str(server.data_dir))
    try:
        quiet = tmp_path / "task_pick_place.pt"  # no detector hands over on its own here
        store_threshold(task_checkpoint, quiet, 1e9, budget=0.0, seeds=[])
        register_checkpoint(database, store, "task_pick_place", quiet, promote=True)
    finally:
        database.close()
    created = create_session(server, mode="autonomy", seed=5)
    with api_client(server) as http:
        seen = asyncio.run(_drive(server, created, http))
        end_session(server, created["id"])
        kept = _indexed(http, created["id"], 1)
        abandoned = _indexed(http, created["id"], 2, status="rewound")
        everything = _indexed(http, created["id"], 3, rewound="include")
        only = _indexed(http, created["id"], 2, rewound="only")
        details = [http.get(f"/api/v1/episodes/{e['id']}").json() for e in everything]

    first, branch = seen["rest"][0], seen["rest"][1]
    assert first["status"] == "rewound" and first["reason"] == "rewind"
    assert branch["rewound_from"]["episode"] == 0
    back_to = branch["rewound_from"]["step"]
    assert first["steps"] - back_to == 20  # 1 s at 20 Hz
    assert seen["rest_events"] == (0, "rewound", 1, branch["rewound_from"])
    assert seen["branch_control"] == ("hold", "takeover:rewind")
    assert seen["correction"] == (1, "human:correction")

    status, body = seen["far"]
    assert status == 422 and body["errors"][0]["loc"] == ["body", "seconds"]
    assert "the valid range is 0.05 to" in body["detail"] and "of episode 1" in body["detail"]
    status, body = seen["other"]
    assert status == 422 and body["errors"][0]["loc"] == ["body", "episode"]
    assert "episode 0 is not the current episode (1)" in body["detail"]
    assert "valid range" in body["detail"]
    for name in ("zero", "text", "nan"):
        assert seen[name][0] == 422, (name, seen[name])
        assert seen[name][1]["errors"][0]["loc"] == ["body", "seconds"], seen[name]

    ended, outcome, new, link = seen["socket_events"]
    assert (ended, outcome, new, link["episode"]) == (1, "rewound", 2, 1)
    ((code, message),) = seen["socket_refused"]
    assert code == "rewind_refused" and "valid range" in message and "of episode 2" in message

    # The index: the last branch by default (what training and exports read); the abandoned
    # ones when asked for, each branch naming the one it continues and the step.
    assert [e["index"] for e in kept] == [2]
    assert [e["index"] for e in abandoned] == [0, 1]
    assert kept[0]["rewound_from_episode_id"] == abandoned[1]["id"]
    assert abandoned[1]["rewound_from_episode_id"] == abandoned[0]["id"]
    assert abandoned[1]["rewound_from_step"] == back_to
    assert kept[0]["rewound_from_step"] == link["step"]
    assert [e["index"] for e in everything] == [0, 1, 2]
    assert [e["index"] for e in only] == [0, 1]
    assert [d["rewound_to"] for d in details] == [[everything[1]["id"]], [everything[2]["id"]], []]

    # The recordings: the abandoned branch whole, with a rewind event naming its successor;
    # the branch starting from the recorded state of the step it went back to.
    recordings = server.data_dir / "recordings" / created["id"]
    old, new = (recordings / f"{created['id']}-{i:04d}.mcap" for i in (0, 1))
    old_steps, new_steps = list(iter_steps(old)), list(iter_steps(new))
    assert len(old_steps) == first["steps"]
    (rewind,) = read_events(old, kind=EventKind.REWIND)
    assert rewind.payload["step"] == back_to and rewind.payload["to_episode"] == 1
    assert read_meta(new).extra["rewound_from"]["step"] == back_to
    recorded, restored = old_steps[back_to].env_state, new_steps[0].env_state
    assert recorded is not None and restored is not None and recorded.keys() == restored.keys()
    for key in recorded:  # PhysX reads the articulation back to within a float32 rounding
        np.testing.assert_allclose(restored[key], recorded[key], rtol=0, atol=1e-7)
    # The branch opened in the operator's hands (hold:correction, by the rewind), held until
    # their input came (its first steps' trigger is then why it held: their input was stale).
    controls = read_events(new, kind=EventKind.CONTROL)
    assert (controls[0].episode_step, controls[0].payload["trigger"]) == (0, "takeover:rewind")
    assert new_steps[0].control_source == "hold"
    assert "human:correction" in {s.control_source for s in new_steps}
    assert all(s.policy_proposal is not None for s in new_steps[1:])  # DAgger labels go on
