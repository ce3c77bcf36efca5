"""The control-source state machine: every teleop transition, and the no-ops."""

from __future__ import annotations

import pytest

from protocol import ControlSource
from server.arbiter import AVAILABLE_MODES, MODE_RULES, ControlArbiter, Signal, UnknownModeError
from storage.db.vocabulary import TRIGGER_PATTERN

H, HOLD = ControlSource.HUMAN, ControlSource.HOLD


def test_starts_in_hold_and_fresh_input_hands_control_to_the_human() -> None:
    arbiter = ControlArbiter("teleop", initial_trigger="failure:no_input")
    assert (arbiter.source, arbiter.trigger) == (HOLD, "failure:no_input")
    assert not arbiter.human_drives
    transition = arbiter.apply(Signal.INPUT_FRESH)
    assert transition is not None
    assert (transition.source, transition.target, transition.trigger) == (HOLD, H, "manual")
    assert arbiter.human_drives


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.INPUT_STALE, "failure:stale_input"),
    (Signal.NO_INPUT, "failure:no_input"),
    (Signal.TRACKING_LOST, "failure:tracking_lost"),
    (Signal.OPERATOR_LEFT, "failure:operator_disconnected"),
    (Signal.PAUSED, "manual"),
    (Signal.EPISODE_OVER, "episode_end"),
])
def test_every_hold_reason_takes_control_from_the_human(signal: Signal, trigger: str) -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_FRESH)
    transition = arbiter.apply(signal)
    assert transition is not None and transition.target == HOLD and transition.trigger == trigger
    assert arbiter.apply(signal) is None  # repeating the cause changes nothing


def test_a_hold_whose_cause_changes_is_a_transition() -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_STALE)
    transition = arbiter.apply(Signal.OPERATOR_LEFT)
    assert transition is not None
    assert (transition.source, transition.target) == (HOLD, HOLD)
    assert transition.trigger == "failure:operator_disconnected"


def test_fresh_input_while_driving_is_no_transition() -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_FRESH)
    assert arbiter.apply(Signal.INPUT_FRESH) is None
    assert arbiter.accepts(Signal.INPUT_STALE)


def test_unknown_and_planned_modes_are_refused() -> None:
    assert AVAILABLE_MODES == ("teleop",)
    with pytest.raises(UnknownModeError, match="available: teleop"):
        ControlArbiter("assist-neural")


def test_recorded_triggers_use_the_provenance_vocabulary() -> None:
    # Everything but the between-episodes hold is recorded and indexed.
    for rules in MODE_RULES.values():
        for rule in rules.values():
            if rule.trigger != "episode_end":
                assert TRIGGER_PATTERN.fullmatch(rule.trigger), rule.trigger
