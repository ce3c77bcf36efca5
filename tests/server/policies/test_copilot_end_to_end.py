"""A copilot session through a real `tandem serve`: a scripted operator socket carries the palm
to the object with the controller (clutch held, the trigger untouched), the hand policy closes
at the object and grips while the operator lifts, a trigger click releases it; the state
message shows the hand policy's phase and grip force throughout, and the recording, the index
and the REST episode detail say the arm was the human's and the hand ``policy:hand``'s."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Iterator

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from protocol import ControllerInput, Pose, State
from sim.objects.catalog import get_object
from sim.scripted.grasps import ability_grasp
from sim.scripted.motion import pose7_to_matrix
from tests.server.live_server import (
    LiveServer,
    api_client,
    create_session,
    end_session,
    first_indexed_episode,
)
from tests.server.operator_socket import OperatorSocket
from tests.server.worker.pose_operator import approach, lifted, segment

pytestmark = pytest.mark.slow

CYLINDER_SEED = 5  # pick_place: a cylinder (side grasp); its first episode resets with it


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("tandem-copilot"), {"TANDEM_RECORD_POINTS": "0"})
    with live.running():
        yield live


class ScriptedOperator:
    """Drives the palm to base-frame poses over the socket (see `tests.server.worker.
    pose_operator`), one sample per control step: each waits for the state that applied it."""

    def __init__(self, socket: OperatorSocket, palm_at_engage: np.ndarray) -> None:
        self.socket = socket
        alignment = socket.welcome.alignment
        self.rotation = np.asarray(alignment.rotation, dtype=float).reshape(3, 3)
        self.scale = float(alignment.scale)
        self.palm_0 = palm_at_engage
        self.states: list[State] = []

    async def move(self, palm: np.ndarray, *, trigger: float = 0.0) -> State:
        a = self.rotation
        turn = a.T @ (palm[:3, :3] @ self.palm_0[:3, :3].T) @ a
        position = a.T @ (palm[:3, 3] - self.palm_0[:3, 3]) / self.scale
        x, y, z, w = Rotation.from_matrix(turn).as_quat()
        seq = self.socket.next_seq()
        await self.socket.send(ControllerInput(
            seq=seq, t=time.time(), grip=1.0, trigger=trigger,
            pose=Pose(p=[float(v) for v in position], q=[float(w), float(x), float(y),
                                                         float(z)])))
        state = await self.socket.wait_for(
            lambda m: m.type == "state" and m.echo_seq is not None and m.echo_seq >= seq)
        self.states.append(state)
        return state


def _pose(pose: Pose) -> np.ndarray:
    return pose7_to_matrix(np.asarray([*pose.p, *pose.q], dtype=float))


async def copilot_episode(server: LiveServer, created: dict) -> tuple[ScriptedOperator, dict]:
    socket = await OperatorSocket.join(server.ws_url, created["id"], created["operator_token"])
    first = await socket.state()
    name, target = next(iter(first.objects.items()))
    grasp = ability_grasp(get_object(name), _pose(target))
    operator = ScriptedOperator(socket, _pose(first.ee_pose))
    seen: dict = {"start_z": float(target.p[2])}
    for palm in approach(_pose(first.ee_pose), grasp):
        await operator.move(palm)
    for _ in range(30):
        await operator.move(grasp.ee_pose)
    for palm in segment(grasp.ee_pose, lifted(grasp.ee_pose), 25, settle=10):
        state = await operator.move(palm)
    seen["lifted"] = state
    up = lifted(grasp.ee_pose)
    for trigger in (1.0, 1.0, 0.0):  # a trigger click: the release
        await operator.move(up, trigger=trigger)
    for _ in range(15):
        await operator.move(up)
    await socket.intent("end_episode")
    await socket.close()
    return operator, seen


def test_a_copilot_episode_grasps_carries_and_releases_through_the_server(
        server: LiveServer) -> None:
    created = create_session(server, mode="copilot", seed=CYLINDER_SEED)
    operator, seen = asyncio.run(copilot_episode(server, created))
    states = operator.states
    hands = [s.hand for s in states]
    assert all(h is not None and h.source == "policy:hand" for h in hands)
    phases = [str(h.phase) for h in hands if h is not None]
    # Open on the way, closing at the object, holding while carried, releasing on the click.
    first_closing = phases.index("closing")
    assert set(phases[:first_closing]) == {"open"}
    assert "holding" in phases and "releasing" in phases
    assert phases.index("releasing") > phases.index("holding")
    lifted_state = seen["lifted"]
    name = next(iter(lifted_state.objects))
    assert lifted_state.objects[name].p[2] > seen["start_z"] + 0.1  # carried up in the hand
    assert lifted_state.hand is not None and lifted_state.hand.phase == "holding"
    assert lifted_state.hand.grip_force > 1.0
    assert {s.control.source for s in states} == {"human"}
    assert end_session(server, created["id"])["status"] == "ended"

    with api_client(server) as client:
        episode = first_indexed_episode(client, created["id"])
        detail = client.get(f"/api/v1/episodes/{episode['id']}").json()
        events = client.get(f"/api/v1/episodes/{episode['id']}/events",
                            params={"kind": "control"}).json()["items"]
    assert set(detail["steps_by_part"]["hand"]) == {"policy:hand"}
    assert set(detail["steps_by_part"]["arm"]) <= {"human", "hold"}
    assert detail["steps_by_part"]["arm"]["human"] > 100
    signals = [e["payload"].get("signal") for e in events]  # the opening segment has none
    assert "hand_at_object" in signals and "hand_released" in signals
    grip = next(e["payload"] for e in events if e["payload"].get("signal") == "hand_at_object")
    assert grip["state"] == "human+policy:hand" and grip["hand_source"] == "policy:hand"
