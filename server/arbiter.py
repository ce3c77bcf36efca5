"""Who controls the robot: one explicit state machine per session, driven by named signals.

The session worker turns what it sees each control step (operator connected? input fresh?
episode running? paused?) and what the operator asks for (intents) into `Signal`s; the arbiter
answers with a `Transition` or nothing. Every transition is published as a ``control`` event and
every recorded step carries the arbiter's current source and trigger (see "Per-step provenance"
in DESIGN.md).

The machine is a transition TABLE per mode rather than code paths, so that the assisted modes of
issue 6 (grasp policy, switcher, corrective takeover) add rows to the same machine: e.g.
``(HUMAN, GRASP_REQUESTED) -> (POLICY_GRASP, "manual")`` or
``(POLICY_GRASP, GRASP_FAILED) -> (HUMAN, "failure:{reason}")``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

from protocol import ControlSource
from server.errors import ServerError


class Signal(StrEnum):
    """What the worker observed or was asked. The liveness signals are raised every step."""

    INPUT_FRESH = "input_fresh"  # connected, running, latest input younger than stale_input_ms
    INPUT_STALE = "input_stale"  # connected, but the latest input is too old
    NO_INPUT = "no_input"  # connected, but nothing to apply has arrived yet
    TRACKING_LOST = "tracking_lost"  # the latest hand sample's tracking confidence is too low
    OPERATOR_LEFT = "operator_left"  # no operator connection
    PAUSED = "paused"  # the session is paused
    EPISODE_OVER = "episode_over"  # between episodes: the last one ended, the next not started


@dataclass(frozen=True)
class Rule:
    target: ControlSource
    trigger: str
    """Why the new source is in control; ``{reason}`` is filled from the signal's reason."""


@dataclass(frozen=True)
class Transition:
    source: ControlSource
    target: ControlSource
    trigger: str
    signal: Signal


_S = ControlSource
# Triggers use the provenance vocabulary of the recordings and the index (manual | switcher |
# failure:<reason> | takeover:<how>): a hold because input stopped is a failure of the human
# source; a pause is someone's manual decision. "episode_end" only ever appears between
# episodes, where nothing is recorded.
_HOLD_REASONS: Mapping[Signal, str] = {
    Signal.INPUT_STALE: "failure:stale_input",
    Signal.NO_INPUT: "failure:no_input",
    Signal.TRACKING_LOST: "failure:tracking_lost",
    Signal.OPERATOR_LEFT: "failure:operator_disconnected",
    Signal.PAUSED: "manual",
    Signal.EPISODE_OVER: "episode_end",
}


def _teleop_rules() -> dict[tuple[ControlSource, Signal], Rule]:
    rules: dict[tuple[ControlSource, Signal], Rule] = {
        (_S.HOLD, Signal.INPUT_FRESH): Rule(_S.HUMAN, "manual"),
    }
    for signal, reason in _HOLD_REASONS.items():
        # From HUMAN and from HOLD: a hold whose cause changes is a transition too, so the
        # recording says why the robot stood still at every step.
        rules[(_S.HUMAN, signal)] = Rule(_S.HOLD, reason)
        rules[(_S.HOLD, signal)] = Rule(_S.HOLD, reason)
    return rules


MODE_RULES: Mapping[str, Mapping[tuple[ControlSource, Signal], Rule]] = {
    "teleop": _teleop_rules(),
}
AVAILABLE_MODES: tuple[str, ...] = tuple(MODE_RULES)
PLANNED_MODES: tuple[str, ...] = ("assist-manual", "assist-neural")
"""Modes the API knows by name but rejects until the grasp policy and switcher land (issue 6)."""


class UnknownModeError(ServerError, ValueError):
    """A mode the arbiter has no transition table for."""


class ControlArbiter:
    """The control-source state machine of one session. Starts in HOLD (nobody has driven yet)."""

    def __init__(self, mode: str, *, initial_trigger: str = "start") -> None:
        try:
            self._rules = MODE_RULES[mode]
        except KeyError:
            raise UnknownModeError(
                f"no arbiter for mode {mode!r}; available: {', '.join(AVAILABLE_MODES)}"
            ) from None
        self.mode = mode
        self.source: ControlSource = ControlSource.HOLD
        self.trigger: str = initial_trigger

    def accepts(self, signal: Signal) -> bool:
        """Whether `signal` means anything in the current state (intents use this to answer)."""
        return (self.source, signal) in self._rules

    def apply(self, signal: Signal, reason: str | None = None) -> Transition | None:
        """Feed one signal; returns the transition it caused, or None if nothing changed."""
        rule = self._rules.get((self.source, signal))
        if rule is None:
            return None
        trigger = rule.trigger.format(reason=reason or "unspecified")
        if rule.target == self.source and trigger == self.trigger:
            return None
        transition = Transition(self.source, rule.target, trigger, signal)
        self.source, self.trigger = rule.target, trigger
        return transition

    @property
    def human_drives(self) -> bool:
        """True when operator input is applied to the robot this step."""
        return self.source in (ControlSource.HUMAN, ControlSource.HUMAN_CORRECTION)
