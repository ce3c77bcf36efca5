"""The shared vocabulary: its words, their relations, and that the wire and its docs agree.

That the index's CHECK constraints list the same values is `tests/migrations/test_vocabulary.py`;
that recordings use them, `tests/storage/recording/test_step.py`.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from protocol import ControlSource, Event, State, decode, encode_binary, encode_json
from protocol.messages import (
    CLIENT_MESSAGE_TYPES,
    MESSAGE_TYPES,
    SERVER_MESSAGE_TYPES,
    ClientMessage,
    ServerMessage,
)
from protocol.vocabulary import (
    FINAL_SESSION_STATUSES,
    LEGACY_EVENT_KINDS,
    LIVE_SESSION_STATUSES,
    TRIGGER_PATTERN,
    EpisodeOutcome,
    EpisodeStatus,
    EventKind,
    SessionStatus,
    TakeoverMethod,
    Trigger,
    TriggerKind,
    canonical_event_kind,
    event_kind_spellings,
    is_recorded_trigger,
    trigger_kind,
)

PROTOCOL_DOC = (Path(__file__).parents[2] / "docs" / "protocol.md").read_text()


def test_session_statuses_are_live_or_final_never_both() -> None:
    assert LIVE_SESSION_STATUSES | FINAL_SESSION_STATUSES == set(SessionStatus)
    assert not LIVE_SESSION_STATUSES & FINAL_SESSION_STATUSES
    assert [s.value for s in SessionStatus] == [
        "starting", "ready", "running", "paused", "ended", "failed", "interrupted"]


def test_an_episode_status_is_running_or_an_outcome_of_the_same_word() -> None:
    assert {s.value for s in EpisodeStatus} == {"running"} | {o.value for o in EpisodeOutcome}
    assert EpisodeStatus.RUNNING.outcome is None
    for outcome in EpisodeOutcome:
        status = EpisodeStatus.of(outcome)
        assert status == outcome and status.outcome is outcome


def test_control_sources_keep_their_binary_positions() -> None:
    # The binary state layout sends a source as its index: reordering breaks every client.
    assert [s.value for s in ControlSource] == [
        "human", "policy:grasp", "policy:task", "human:correction", "hold", "policy:hand"]
    documented = re.search(r"control\.source u8 \(([^)]*)\)", PROTOCOL_DOC)
    assert documented is not None
    assert documented.group(1) == ", ".join(f"{i} {s}" for i, s in enumerate(ControlSource))


@pytest.mark.parametrize("source", list(ControlSource))
def test_every_control_source_crosses_the_wire_in_both_encodings(source: ControlSource) -> None:
    state = State(seq=1, t=0.0, step=0, episode=0, sim_time=0.0, qpos=[0.0],
                  ee_pose={"p": [0.0, 0.0, 0.0]}, objects={},
                  control={"source": source.value, "trigger": "manual"},
                  timing={"loop_overruns": 0})
    for frame in (encode_json(state), encode_binary(state)):
        decoded = decode(frame)
        assert isinstance(decoded, State) and decoded.control.source is source


@pytest.mark.parametrize("text", [
    "manual", "switcher", "failure:object_dropped", "failure:no_input", "failure:grasp.v2-x",
    "takeover:button", "takeover:motion",
])
def test_recorded_triggers_round_trip(text: str) -> None:
    trigger = Trigger.parse(text)
    assert str(trigger) == text and trigger.recorded and is_recorded_trigger(text)
    assert trigger_kind(text) is trigger.kind


@pytest.mark.parametrize("text", [
    "", "Manual", "manual:x", "failure", "failure:", "failure:Bad", "failure:_x",
    "takeover", "takeover:voice", "switcher:1", "control_change", "episode_end:x",
])
def test_words_outside_the_trigger_vocabulary_are_refused(text: str) -> None:
    with pytest.raises(ValueError, match="not a trigger"):
        Trigger.parse(text)
    assert not is_recorded_trigger(text) and trigger_kind(text) is None


def test_the_hold_between_episodes_is_a_trigger_of_the_wire_only() -> None:
    between = Trigger.parse("episode_end")
    assert between.kind is TriggerKind.EPISODE_END and not between.recorded
    assert not is_recorded_trigger("episode_end") and not TRIGGER_PATTERN.fullmatch("episode_end")


def test_triggers_are_built_from_their_parts() -> None:
    assert str(Trigger.failure("not_lifted")) == "failure:not_lifted"
    assert str(Trigger.takeover(TakeoverMethod.MOTION)) == "takeover:motion"
    assert str(Trigger(TriggerKind.MANUAL)) == "manual"
    with pytest.raises(ValueError):
        Trigger(TriggerKind.MANUAL, "why")
    with pytest.raises(ValueError):
        Trigger.failure("Not A Reason")
    assert not is_recorded_trigger(3)


def test_control_change_is_the_old_name_of_control() -> None:
    assert LEGACY_EVENT_KINDS == {"control_change": EventKind.CONTROL}
    assert canonical_event_kind("control_change") is EventKind.CONTROL
    assert canonical_event_kind("control") == EventKind.CONTROL
    assert canonical_event_kind("takeover") == "takeover"  # the open set passes through
    assert event_kind_spellings("control") == {"control", "control_change"}
    assert event_kind_spellings("control_change") == {"control", "control_change"}
    assert event_kind_spellings("episode_end") == {"episode_end"}


def test_the_documented_wire_events_are_event_kinds() -> None:
    section = PROTOCOL_DOC.split("\n## Events\n", 1)[1].split("\n## ", 1)[0]
    table = section.split("|---|---|\n", 1)[1]  # past the header row
    documented = re.findall(r"^\| `([a-z_.]+)` \|", table, flags=re.MULTILINE)
    assert documented and {EventKind(kind) for kind in documented} == {
        EventKind.EPISODE_START, EventKind.EPISODE_END, EventKind.CONTROL, EventKind.DEVICE,
        EventKind.RECORDING_CLOSED, EventKind.TAKEOVER, EventKind.REWIND, EventKind.SESSION_END}
    event = Event(seq=0, t=0.0, kind=EventKind.CONTROL, data={"source": "human"})
    assert '"kind":"control"' in encode_json(event)


def test_message_types_are_read_from_the_unions() -> None:
    def tags(union: object) -> set[str]:
        from typing import get_args

        models = get_args(get_args(union)[0])
        return {model.model_fields["type"].default for model in models}

    assert CLIENT_MESSAGE_TYPES == tags(ClientMessage)
    assert SERVER_MESSAGE_TYPES == tags(ServerMessage)
    assert not CLIENT_MESSAGE_TYPES & SERVER_MESSAGE_TYPES
    assert MESSAGE_TYPES == CLIENT_MESSAGE_TYPES | SERVER_MESSAGE_TYPES
    assert {"hello", "controller", "state", "event"} <= MESSAGE_TYPES
