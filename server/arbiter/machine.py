"""The arbiter itself: one session's state in its mode's table, and the transitions it answers."""

from __future__ import annotations

from dataclasses import dataclass

from protocol import ControlSource
from protocol.control_states import AUTONOMOUS_STATES, ControlState
from server.arbiter.rules import (
    HAND_HELD_STATES,
    STATE_ACTIONS,
    SUPERSTATE_OF,
    Action,
    StateActions,
    Superstate,
    Table,
    rules_for,
)
from server.arbiter.states import SOURCE_OF, Signal


@dataclass(frozen=True)
class Transition:
    source: ControlSource
    target: ControlSource
    trigger: str
    signal: Signal
    previous_state: ControlState
    state: ControlState
    actions: tuple[Action, ...] = ()
    """What the mode performs for it, in order (see `_actions_between`)."""

    @property
    def hand_held(self) -> bool:
        """Whether the hand holds the policy's grasp after it."""
        return self.state in HAND_HELD_STATES


def _actions_between(previous: ControlState, state: ControlState,
                     effects: tuple[Action, ...]) -> tuple[Action, ...]:
    """Exit actions (the state's, then its superstate's unless the target shares it), the
    rule's effects, entry actions (the superstate's if newly entered, then the state's). A rule
    that only changes the trigger performs its effects alone."""
    if previous == state:
        return effects
    group_before, group_after = SUPERSTATE_OF.get(previous), SUPERSTATE_OF.get(state)
    exits: list[ControlState | Superstate] = [previous]
    entries: list[ControlState | Superstate] = [state]
    if group_before != group_after:
        if group_before is not None:
            exits.append(group_before)
        if group_after is not None:
            entries.insert(0, group_after)
    empty = StateActions()
    return (*(a for s in exits for a in STATE_ACTIONS.get(s, empty).exit), *effects,
            *(a for s in entries for a in STATE_ACTIONS.get(s, empty).entry))


class ControlArbiter:
    """The control-source state machine of one session. Starts in HOLD (nobody has driven yet).

    `rules` overrides the mode's table (for tables no mode serves yet, e.g. `corrective_rules`).
    It only decides: the `Transition` it answers names the actions that someone else performs
    (`server.worker.control.SessionControl`), including any signal an action answers with.
    """

    def __init__(self, mode: str, *, initial_trigger: str = "start",
                 rules: Table | None = None) -> None:
        self._rules = rules_for(mode) if rules is None else rules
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
                                self.state, rule.target,
                                _actions_between(self.state, rule.target, rule.effects))
        self.state, self.trigger = rule.target, trigger
        return transition

    @property
    def human_drives(self) -> bool:
        """True when operator input is applied to the robot (arm, at least) this step."""
        return self.source in (ControlSource.HUMAN, ControlSource.HUMAN_CORRECTION)

    @property
    def policy_drives(self) -> bool:
        return self.state in (ControlState.POLICY_GRASP, ControlState.CORRECTION_GRASP,
                              *AUTONOMOUS_STATES)

    @property
    def hand_held(self) -> bool:
        """True while the hand keeps the grasp policy's posture (split authority)."""
        return self.state in HAND_HELD_STATES
