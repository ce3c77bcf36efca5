"""An autonomy session through a real `tandem serve`: the task policy (registered as
``task_pick_place@1``) drives while a scripted operator socket watches; the operator takes over
with the button and its very next sample is applied as a correction, drives a little, and hands
back; the policy drives again. The recording says who drove each step, holds the policy's
proposal on every step (the DAgger label, on the correction too) and the take-over's
pre-intervention window; the REST episode detail counts both sources."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from pathlib import Path

import pytest

from protocol import State
from protocol.vocabulary import EventKind
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint
from server.worker.autonomy.budget import store_threshold
from storage.recording import read_episode
from tests.server.live_server import (
    LiveServer,
    api_client,
    create_session,
    end_session,
    first_indexed_episode,
)
from tests.server.operator_socket import OperatorSocket

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("tandem-autonomy"), {"TANDEM_RECORD_POINTS": "0"})
    with live.running():
        yield live


async def _sample(socket: OperatorSocket, p: list[float], grip: float) -> State:
    """Send a sample; the state of the step that applied it (a correction's)."""
    seq = await socket.controller(p, grip=grip)
    state: State = await socket.wait_for(
        lambda m: m.type == "state" and m.echo_seq is not None and m.echo_seq >= seq)
    return state


async def _watch(socket: OperatorSocket, p: list[float]) -> State:
    """Send an unclutched sample while the policy drives (it applies none): the next state."""
    await socket.controller(p, grip=0.0)
    await socket.state()
    state: State = await socket.state()
    return state


async def _source(socket: OperatorSocket, source: str) -> State:
    state: State = await socket.wait_for(lambda m: m.type == "state"
                                         and m.control.source == source)
    return state


async def correct_once(server: LiveServer, created: dict) -> dict[str, object]:
    socket = await OperatorSocket.join(server.ws_url, created["id"], created["operator_token"])
    seen: dict[str, object] = {}
    await _source(socket, "policy:task")  # connected is enough: the policy drives
    for _ in range(10):
        state = await _watch(socket, [0.0, 0.0, 0.0])
    seen["before"] = state.control.source
    await socket.intent("take_over")
    first = await _sample(socket, [0.0, 0.0, 0.0], grip=1.0)
    seen["first"] = (first.control.source, first.control.trigger)
    for i in range(15):
        await _sample(socket, [0.0, 0.003 * i, 0.0], grip=1.0)
    await _sample(socket, [0.0, 0.045, 0.0], grip=0.0)  # applied: the clutch opens
    await socket.intent("hand_back")
    back = await _source(socket, "policy:task")
    seen["back"] = back.control.trigger
    for _ in range(10):
        state = await _watch(socket, [0.0, 0.045, 0.0])
    seen["after"] = state.control.source
    await socket.intent("end_episode")
    await socket.close()
    return seen


def test_an_autonomy_session_takes_over_and_hands_back_through_the_server(
        server: LiveServer, task_checkpoint: Path, tmp_path: Path) -> None:
    database, store = open_server_storage(f"sqlite:///{server.data_dir / 'tandem.db'}",
                                          str(server.data_dir))
    try:
        # The detectors' uncertainty threshold is stored with the checkpoint; this one never
        # fires, since this test is about the operator's hand-overs (the detectors have theirs).
        quiet = tmp_path / "task_pick_place.pt"
        store_threshold(task_checkpoint, quiet, 1e9, budget=0.0, seeds=[])
        assert register_checkpoint(database, store, "task_pick_place", quiet,
                                   promote=True).label == (
            "task_pick_place@1")
        created = create_session(server, mode="autonomy", seed=3)
        seen = asyncio.run(correct_once(server, created))
        assert seen == {"before": "policy:task", "first": ("human:correction",
                                                          "takeover:button"),
                        "back": "manual", "after": "policy:task"}
        assert end_session(server, created["id"])["status"] == "ended"

        with api_client(server) as client:
            episode = first_indexed_episode(client, created["id"])
            detail = client.get(f"/api/v1/episodes/{episode['id']}").json()
        by_source = detail["steps_by_source"]
        assert by_source["policy:task"] > 10 and by_source["human:correction"] >= 16
        assert set(detail["steps_by_part"]["hand"]) <= {"policy:task", "human:correction",
                                                         "hold"}

        key = episode["recording_key"]
        _, steps_iter, events = read_episode(store.get_file(key, tmp_path / "episode.mcap"))
        steps = list(steps_iter)
        sources = [s.control_source for s in steps]
        first_human = sources.index("human:correction")
        assert all(s.policy_proposal is not None for s in steps[1:])  # the DAgger labels
        assert {s.policy_version for s in steps} == {"task_pick_place@1"}
        takeover = [e for e in events if e.kind == EventKind.TAKEOVER]
        assert [(e.payload["step"], e.payload["window_start_step"]) for e in takeover] == [
            (first_human, first_human - 15)]
        assert "policy:task" in sources[first_human:]  # handed back in the same episode
    finally:
        database.close()
