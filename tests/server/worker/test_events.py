"""The typed session events: each kind crosses the real pipe as itself, and its payload is the
``data`` the wire, the index and the recordings have always carried."""

from __future__ import annotations

import json
import os
import threading

import pytest

from protocol import ControlSource, Event
from server.arbiter import ControlState, Signal
from server.worker.events import (
    ControlChanged,
    ControlStamp,
    EpisodeEnded,
    EpisodeStarted,
    GraspHandOver,
    OperatorConnected,
    OperatorDisconnected,
    PolicyVersions,
    RecordingClosed,
    RecordingTotals,
    SessionEvent,
)
from server.worker.ipc import ThreadedPipeWriter, read_frames_forever

VERSIONS = PolicyVersions("grasp@3", "switcher@2", 0.9)
STARTED = EpisodeStarted(
    episode=1, episode_id="s-0001", seed=4, reset_options={"object_id": "cylinder_00"},
    task="pick_place", robot="xarm7_ability", target_object="cylinder_00",
    recording="/data/s/s-0001.mcap",
    control=ControlStamp(ControlSource.HOLD, "failure:no_input", 0.0), policies=VERSIONS,
    wall_time=1.5)
HAND_OVER = ControlChanged(
    episode=1, step=40, source=ControlSource.POLICY_GRASP, trigger="switcher",
    previous=ControlSource.HUMAN, signal=Signal.SWITCH_FIRED, sim_time=2.0,
    state=ControlState.POLICY_GRASP, previous_state=ControlState.HUMAN, policies=VERSIONS,
    hand_over=GraspHandOver(3.5, (0.1,) * 13, {"sampled": 128, "distance": 0.02}),
    wall_time=2.5)
TELEOP_HOLD = ControlChanged(
    episode=0, step=7, source=ControlSource.HOLD, trigger="failure:stale_input",
    previous=ControlSource.HUMAN, signal=Signal.INPUT_STALE, sim_time=0.35,
    state=ControlState.HOLD, previous_state=ControlState.HUMAN, policies=None, hand_over=None,
    wall_time=3.0)
ENDED = EpisodeEnded(episode=1, step=90, outcome="succeeded", reason="task_success", steps=90,
                     sim_time=4.5, duration_s=5.0, success=True, wall_time=4.0)
CLOSED = RecordingClosed(episode=1, totals=RecordingTotals("/data/s/s-0001.mcap", 90, 0, 4096),
                         error=None, wall_time=5.0)
EVENTS: list[SessionEvent] = [
    STARTED, HAND_OVER, TELEOP_HOLD, ENDED, CLOSED,
    RecordingClosed(episode=2, totals=None, error="OSError: disk full", wall_time=6.0),
    OperatorConnected(episode=None, connection=3, resumed=True, wall_time=7.0),
    OperatorDisconnected(episode=1, connection=3, wall_time=8.0),
]


def test_every_kind_crosses_the_pipe_as_itself() -> None:
    read_fd, write_fd = os.pipe()
    received: list[object] = []
    reader = threading.Thread(target=read_frames_forever, args=(read_fd, received.append))
    reader.start()
    writer = ThreadedPipeWriter(write_fd)
    for event in EVENTS:
        writer.send(event)
    writer.close()
    os.close(write_fd)
    reader.join(10.0)
    os.close(read_fd)
    assert received == EVENTS
    assert [type(m) for m in received] == [type(e) for e in EVENTS]


def test_payloads_are_the_data_the_wire_has_always_carried() -> None:
    assert STARTED.payload() == {
        "seed": 4, "reset_options": {"object_id": "cylinder_00"}, "episode_id": "s-0001",
        "task": "pick_place", "robot": "xarm7_ability", "target_object": "cylinder_00",
        "recording": "/data/s/s-0001.mcap",
        "control": {"source": "hold", "trigger": "failure:no_input", "sim_time": 0.0},
        "policy_version": "grasp@3", "switcher_version": "switcher@2", "switch_threshold": 0.9}
    assert HAND_OVER.payload() == {
        "source": "policy:grasp", "trigger": "switcher", "previous": "human",
        "signal": "switch_fired", "sim_time": 2.0, "state": "policy:grasp",
        "previous_state": "human", "hand_held": False, "policy_version": "grasp@3",
        "switcher_version": "switcher@2", "switch_threshold": 0.9, "plan_ms": 3.5,
        "grasp": [0.1] * 13, "plan": {"sampled": 128, "distance": 0.02}}
    # Teleop's control events never carried the arbiter's states (it never splits authority).
    assert TELEOP_HOLD.payload() == {"source": "hold", "trigger": "failure:stale_input",
                                     "previous": "human", "signal": "input_stale",
                                     "sim_time": 0.35}
    assert ENDED.payload() == {"outcome": "succeeded", "reason": "task_success", "steps": 90,
                               "sim_time": 4.5, "duration_s": 5.0, "success": True}
    assert CLOSED.payload() == {"error": None, "path": "/data/s/s-0001.mcap",
                                "steps_written": 90, "steps_dropped": 0, "bytes": 4096}
    assert EVENTS[5].payload() == {"error": "OSError: disk full"}
    assert EVENTS[6].payload() == {"connection": 3, "resumed": True}


def test_a_failed_plan_and_a_session_without_a_switcher_leave_their_keys_out() -> None:
    manual = PolicyVersions("grasp@3", None)
    assert manual.payload() == {"policy_version": "grasp@3", "switcher_version": None}
    assert GraspHandOver(1.25).payload() == {"plan_ms": 1.25}


def test_kinds_are_the_wire_names() -> None:
    assert [e.kind for e in EVENTS] == [
        "episode_start", "control", "control", "episode_end", "recording_closed",
        "recording_closed", "operator_connected", "operator_disconnected"]


@pytest.mark.parametrize("event", EVENTS, ids=lambda e: e.kind)
def test_the_operator_reads_each_payload_as_json(event: SessionEvent) -> None:
    """What `LiveSession` forwards: the wire `Event` with the payload as its data."""
    wire = Event(seq=1, t=0.0, kind=event.kind, step=event.step, episode=event.episode,
                 data=event.payload())
    back = Event.model_validate_json(wire.model_dump_json())
    assert back.data == json.loads(json.dumps(event.payload()))
    assert (back.kind, back.step, back.episode) == (event.kind, event.step, event.episode)
