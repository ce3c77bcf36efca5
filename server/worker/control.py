"""The running episode's arbiter, with what its transitions declare performed and announced.

`SessionControl` feeds each signal to the arbiter and, for each transition it answers, performs
the actions the transition lists (`server.arbiter.rules.STATE_ACTIONS`) through the session's
mode, then announces it (the loop turns that into a ``control`` event, on the wire and in the
recording). An action may answer with a signal (`server.arbiter.ACTION_ANSWERS`): a
grasp that cannot be planned answers ``grasp_failed``, a state the human drives again answers
with how the operator's input was judged at this step. Those go to the arbiter next, through
its table, after the transition that caused them was announced, so the events come in the
order things happened.

It also keeps who produces each part's command (`parts`: the mode's `part_sources` of the
state), renewed at every transition before it is announced, so that the event of a change and
the steps after it name the same parts.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from protocol import ControlSource
from protocol.vocabulary import Trigger
from server.arbiter import ACTION_ANSWERS, Action, ControlArbiter, ControlState, Signal, Transition
from server.errors import ServerError
from server.worker.events import GraspHandOver, PartSources
from server.worker.modes.base import ActionResult, ControlMode

MAX_CHAIN = 8
"""Transitions one signal may cause, answers included; more is a table that loops."""
INITIAL_TRIGGER = str(Trigger.failure("no_input"))
"""Every episode starts in a hold: nobody has driven yet."""

Announce = Callable[[Transition, GraspHandOver | None], None]


class ControlLoopError(ServerError):
    """An action answered with a signal it does not declare, or answers chained without end."""


class SessionControl:
    def __init__(self, mode: ControlMode, announce: Announce) -> None:
        self._mode = mode
        self._announce = announce
        self.arbiter = ControlArbiter(mode.name, initial_trigger=INITIAL_TRIGGER)
        self._judged: Signal | None = None
        self._parts = mode.part_sources(self.arbiter.state)

    def restart(self) -> None:
        """A new episode: a fresh arbiter, in a hold (no actions: nothing was driving)."""
        self.arbiter = ControlArbiter(self._mode.name, initial_trigger=INITIAL_TRIGGER)
        self._parts = self._mode.part_sources(self.arbiter.state)

    # ------------------------------------------------------------------ what modes see

    @property
    def state(self) -> ControlState:
        return self.arbiter.state

    @property
    def source(self) -> ControlSource:
        return self.arbiter.source

    @property
    def trigger(self) -> str:
        return self.arbiter.trigger

    @property
    def parts(self) -> PartSources:
        """Who produces the arm's and the hand's commands in the current state."""
        return self._parts

    @property
    def human_drives(self) -> bool:
        return self.arbiter.human_drives

    @property
    def policy_drives(self) -> bool:
        return self.arbiter.policy_drives

    def accepts(self, signal: Signal) -> bool:
        return self.arbiter.accepts(signal)

    # ------------------------------------------------------------------ signals

    def judge_input(self, liveness: Signal) -> None:
        """This control step's judgement of the operator's input: raised, and kept until
        `forget_input` for the states the human drives again within the step."""
        self._judged = liveness
        self.raise_signal(liveness)

    def forget_input(self) -> None:
        """The step is over: the next one judges the input anew (intents, which come before
        it, find no judgement and leave it to the step)."""
        self._judged = None

    def raise_signal(self, signal: Signal, reason: str | None = None) -> None:
        pending: deque[tuple[Signal, str | None]] = deque([(signal, reason)])
        transitions = 0
        while pending:
            signal, reason = pending.popleft()
            transition = self.arbiter.apply(signal, reason)
            if transition is None:
                continue
            transitions += 1
            if transitions > MAX_CHAIN:
                raise ControlLoopError(f"{transitions} transitions from one signal: the table "
                                       f"loops at {transition.state.value} on {signal.value}")
            hand_over = None
            for action in transition.actions:
                result = self._perform(action)
                if result.hand_over is not None:
                    hand_over = result.hand_over
                if result.answer is not None:
                    pending.append((result.answer, result.reason))
            self._parts = self._mode.part_sources(transition.state)
            self._announce(transition, hand_over)

    def _perform(self, action: Action) -> ActionResult:
        if action == Action.JUDGE_INPUT:
            result = ActionResult(self._judged)
        else:
            result = self._mode.perform(action)
        if result.answer is not None and result.answer not in ACTION_ANSWERS.get(action, ()):
            raise ControlLoopError(f"{action.value} answered {result.answer.value}, which "
                                   "the arbiter's ACTION_ANSWERS does not declare")
        return result
