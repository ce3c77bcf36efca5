"""Who controls the robot: one explicit state machine per session, driven by named signals.

The session worker turns what it sees each control step (operator connected? input fresh?
episode running? paused?) and what the operator asks for (intents) into `Signal`s; the arbiter
answers with a `Transition` or nothing. Every transition is published as a ``control`` event and
every recorded step carries the arbiter's current source and trigger (see "Per-step provenance"
in docs/architecture.md).

The machine is a transition TABLE per mode rather than code paths: the assisted modes of issue 6
are rows in the same machine, e.g. ``(HUMAN, GRASP_REQUESTED) -> (POLICY_GRASP, "manual")`` or
``(POLICY_GRASP, GRASP_FAILED) -> (HUMAN, "failure:{reason}")``. Its states are `ControlState`s,
one more than the recorded `ControlSource`s where authority is split (``grasp_held``: the human
drives the arm, the hand holds the policy's grasp), so split arm/hand authority and corrective
takeover (`corrective_rules`) are tables of this machine too.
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
    # Assisted modes (issue 6).
    GRASP_REQUESTED = "grasp_requested"  # the operator's request_grasp intent
    SWITCH_FIRED = "switch_fired"  # the switcher's probability crossed its threshold
    GRASP_SUCCEEDED = "grasp_succeeded"  # the grasp policy lifted the object: hand it back
    GRASP_FAILED = "grasp_failed"  # not lifted / timeout / no feasible candidate (reason given)
    TAKE_OVER_BUTTON = "take_over_button"  # the operator's take_over intent
    TAKE_OVER_MOTION = "take_over_motion"  # the clutched device moved beyond the threshold
    HAND_RELEASED = "hand_released"  # the operator opened the hand / sent hand_back
    # Autonomy with corrective takeover (planned; rows below, no mode uses them yet).
    TASK_POLICY_FAILED = "task_policy_failed"
    HAND_BACK = "hand_back"  # the correcting human returns control to the task policy


class ControlState(StrEnum):
    """The arbiter's states. Each records as one `ControlSource` (`SOURCE_OF`); ``grasp_held``
    is split authority: the human drives the arm while the hand holds the policy's grasp."""

    HOLD = "hold"
    HUMAN = "human"
    POLICY_GRASP = "policy:grasp"
    GRASP_HELD = "human+grasp_held"
    GRASP_HELD_HOLD = "hold+grasp_held"  # input stopped while the grasp is held
    POLICY_TASK = "policy:task"
    HUMAN_CORRECTION = "human:correction"


SOURCE_OF: Mapping[ControlState, ControlSource] = {
    ControlState.HOLD: ControlSource.HOLD,
    ControlState.HUMAN: ControlSource.HUMAN,
    ControlState.POLICY_GRASP: ControlSource.POLICY_GRASP,
    # The human moves the arm, so the step is the human's; the held hand is recorded as the
    # action's hand part and as the hand_held flag of the control events.
    ControlState.GRASP_HELD: ControlSource.HUMAN,
    ControlState.GRASP_HELD_HOLD: ControlSource.HOLD,
    ControlState.POLICY_TASK: ControlSource.POLICY_TASK,
    ControlState.HUMAN_CORRECTION: ControlSource.HUMAN_CORRECTION,
}
HAND_HELD_STATES = frozenset({ControlState.GRASP_HELD, ControlState.GRASP_HELD_HOLD})


@dataclass(frozen=True)
class Rule:
    target: ControlState
    trigger: str
    """Why the new source is in control; ``{reason}`` is filled from the signal's reason."""


@dataclass(frozen=True)
class Transition:
    source: ControlSource
    target: ControlSource
    trigger: str
    signal: Signal
    previous_state: ControlState
    state: ControlState


Table = Mapping[tuple[ControlState, Signal], Rule]
_C = ControlState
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
_INPUT_LOSS = (Signal.INPUT_STALE, Signal.NO_INPUT, Signal.TRACKING_LOST)


def _teleop_rules() -> dict[tuple[ControlState, Signal], Rule]:
    rules: dict[tuple[ControlState, Signal], Rule] = {
        (_C.HOLD, Signal.INPUT_FRESH): Rule(_C.HUMAN, "manual"),
    }
    for signal, reason in _HOLD_REASONS.items():
        # From HUMAN and from HOLD: a hold whose cause changes is a transition too, so the
        # recording says why the robot stood still at every step.
        rules[(_C.HUMAN, signal)] = Rule(_C.HOLD, reason)
        rules[(_C.HOLD, signal)] = Rule(_C.HOLD, reason)
    return rules


def _grasp_rules(*, switcher: bool) -> dict[tuple[ControlState, Signal], Rule]:
    """Teleop plus the grasp hand-over of Neural Teleop Sec. III: human -> policy:grasp ->
    (success) human with the hand held -> (release) human; failure and takeover go straight
    back to the human."""
    rules = _teleop_rules()
    rules[(_C.HUMAN, Signal.GRASP_REQUESTED)] = Rule(_C.POLICY_GRASP, "manual")
    if switcher:
        rules[(_C.HUMAN, Signal.SWITCH_FIRED)] = Rule(_C.POLICY_GRASP, "switcher")
    rules.update({
        (_C.POLICY_GRASP, Signal.GRASP_SUCCEEDED): Rule(_C.GRASP_HELD, "manual"),
        (_C.POLICY_GRASP, Signal.GRASP_FAILED): Rule(_C.HUMAN, "failure:{reason}"),
        (_C.POLICY_GRASP, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN, "takeover:button"),
        (_C.POLICY_GRASP, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN, "takeover:motion"),
        # The policy needs no operator input (stale input or lost tracking do not stop it),
        # but nobody supervising it, or a pause, does.
        (_C.POLICY_GRASP, Signal.OPERATOR_LEFT): Rule(_C.HOLD, "failure:operator_disconnected"),
        (_C.POLICY_GRASP, Signal.PAUSED): Rule(_C.HOLD, "manual"),
        (_C.POLICY_GRASP, Signal.EPISODE_OVER): Rule(_C.HOLD, "episode_end"),
        (_C.GRASP_HELD, Signal.HAND_RELEASED): Rule(_C.HUMAN, "manual"),
        (_C.GRASP_HELD, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN, "takeover:button"),
        (_C.GRASP_HELD_HOLD, Signal.INPUT_FRESH): Rule(_C.GRASP_HELD, "manual"),
        (_C.GRASP_HELD_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, "episode_end"),
        (_C.GRASP_HELD, Signal.EPISODE_OVER): Rule(_C.HOLD, "episode_end"),
        (_C.GRASP_HELD, Signal.PAUSED): Rule(_C.GRASP_HELD_HOLD, "manual"),
        (_C.GRASP_HELD_HOLD, Signal.PAUSED): Rule(_C.GRASP_HELD_HOLD, "manual"),
    })
    for signal in (*_INPUT_LOSS, Signal.OPERATOR_LEFT):
        # The arm stops but the hand keeps its grasp: the object must not drop because a
        # packet was late.
        rules[(_C.GRASP_HELD, signal)] = Rule(_C.GRASP_HELD_HOLD, _HOLD_REASONS[signal])
        rules[(_C.GRASP_HELD_HOLD, signal)] = Rule(_C.GRASP_HELD_HOLD, _HOLD_REASONS[signal])
    return rules


def corrective_rules() -> dict[tuple[ControlState, Signal], Rule]:
    """Autonomy with corrective takeover (DexGrasp Copilot): the task policy drives, a human
    takes over on failure or at will and hands back. No mode uses it until a task policy
    exists; the rows are here so that mode is a table, not a second machine."""
    rules = _grasp_rules(switcher=False)
    rules.update({
        (_C.POLICY_TASK, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN_CORRECTION, "takeover:button"),
        (_C.POLICY_TASK, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN_CORRECTION, "takeover:motion"),
        (_C.POLICY_TASK, Signal.TASK_POLICY_FAILED): Rule(_C.HUMAN_CORRECTION,
                                                          "failure:{reason}"),
        (_C.HUMAN_CORRECTION, Signal.HAND_BACK): Rule(_C.POLICY_TASK, "manual"),
        (_C.POLICY_TASK, Signal.OPERATOR_LEFT): Rule(_C.HOLD, "failure:operator_disconnected"),
        (_C.POLICY_TASK, Signal.PAUSED): Rule(_C.HOLD, "manual"),
        (_C.POLICY_TASK, Signal.EPISODE_OVER): Rule(_C.HOLD, "episode_end"),
    })
    for signal, reason in _HOLD_REASONS.items():
        rules[(_C.HUMAN_CORRECTION, signal)] = Rule(_C.HOLD, reason)
    return rules


MODE_RULES: Mapping[str, Table] = {
    "teleop": _teleop_rules(),
    "assist-manual": _grasp_rules(switcher=False),
    "assist-neural": _grasp_rules(switcher=True),
}
AVAILABLE_MODES: tuple[str, ...] = tuple(MODE_RULES)
ASSISTED_MODES: tuple[str, ...] = ("assist-manual", "assist-neural")
PLANNED_MODES: tuple[str, ...] = ()
"""Modes the API knows by name but rejects until their policy lands (none at present; the
corrective-takeover table `corrective_rules` waits for a task policy)."""


class UnknownModeError(ServerError, ValueError):
    """A mode the arbiter has no transition table for."""


class ControlArbiter:
    """The control-source state machine of one session. Starts in HOLD (nobody has driven yet).

    `rules` overrides the mode's table (for tables no mode serves yet, e.g. `corrective_rules`).
    """

    def __init__(self, mode: str, *, initial_trigger: str = "start",
                 rules: Table | None = None) -> None:
        if rules is None:
            try:
                rules = MODE_RULES[mode]
            except KeyError:
                raise UnknownModeError(
                    f"no arbiter for mode {mode!r}; available: {', '.join(AVAILABLE_MODES)}"
                ) from None
        self._rules = rules
        self.mode = mode
        self.state: ControlState = ControlState.HOLD
        self.trigger: str = initial_trigger

    @property
    def source(self) -> ControlSource:
        """What the recording says controls the robot in the current state."""
        return SOURCE_OF[self.state]

    def accepts(self, signal: Signal) -> bool:
        """Whether `signal` means anything in the current state (intents use this to answer)."""
        return (self.state, signal) in self._rules

    def apply(self, signal: Signal, reason: str | None = None) -> Transition | None:
        """Feed one signal; returns the transition it caused, or None if nothing changed."""
        rule = self._rules.get((self.state, signal))
        if rule is None:
            return None
        trigger = rule.trigger.format(reason=reason or "unspecified")
        if rule.target == self.state and trigger == self.trigger:
            return None
        transition = Transition(self.source, SOURCE_OF[rule.target], trigger, signal,
                                self.state, rule.target)
        self.state, self.trigger = rule.target, trigger
        return transition

    @property
    def human_drives(self) -> bool:
        """True when operator input is applied to the robot (arm, at least) this step."""
        return self.source in (ControlSource.HUMAN, ControlSource.HUMAN_CORRECTION)

    @property
    def policy_drives(self) -> bool:
        return self.state in (ControlState.POLICY_GRASP, ControlState.POLICY_TASK)

    @property
    def hand_held(self) -> bool:
        """True while the hand keeps the grasp policy's posture (split authority)."""
        return self.state in HAND_HELD_STATES
