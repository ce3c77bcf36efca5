"""Who has the robot, as the operator learns it from the server's ``control`` events.

In the assisted modes authority moves between the operator and the grasp policy. The server
announces every move as a ``control`` event (``source``, ``trigger`` and, in these modes, the
arbiter ``state`` and ``previous_state``), which a real client shows on its display. The state
stream's ``control`` field alone cannot tell a held grasp from plain teleoperation (both are
``human``/``manual``) and can miss a hand-over that failed within one control step (planning
found no candidate), so the operator reads the events.

:func:`hand_over_outcome` reduces the events since a mark to what a person needs to know:
did a policy take the robot, and how did it give it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any

from protocol import ControlSource, TriggerKind
from protocol.control_states import ControlState
from protocol.vocabulary import trigger_kind

POLICY_SOURCE = ControlSource.POLICY_GRASP
# States, not sources: the grasp policy driving at a request (the assisted modes, an autonomy
# correction), and the hand holding its grasp after it while the operator drives the arm.
GRASP_STATES = frozenset({ControlState.POLICY_GRASP, ControlState.CORRECTION_GRASP})
HELD_STATES = frozenset({ControlState.GRASP_HELD, ControlState.CORRECTION_GRASP_HELD})


@dataclass(frozen=True)
class ControlChange:
    """One ``control`` event as received."""

    source: str
    trigger: str
    state: str | None
    previous_state: str | None
    received_at: float
    sim_time: float | None = None
    """The episode's simulated time the change applies from (the server's stamp)."""
    step: int | None = None
    """The episode step it applies from (the event's ``step``)."""

    @classmethod
    def from_event_data(cls, data: dict[str, Any], received_at: float,
                        step: int | None = None) -> ControlChange:
        sim_time = data.get("sim_time")
        return cls(str(data.get("source", "")), str(data.get("trigger", "")),
                   _str_or_none(data.get("state")), _str_or_none(data.get("previous_state")),
                   received_at, float(sim_time) if isinstance(sim_time, int | float) else None,
                   step)

    def as_dict(self) -> dict[str, Any]:
        """What an evaluation's records keep of it (not the operator's clock)."""
        return {"source": self.source, "trigger": self.trigger, "state": self.state,
                "previous_state": self.previous_state, "sim_time": self.sim_time,
                "step": self.step}


class ControlLog:
    """Every control change of the current episode, in arrival order."""

    def __init__(self) -> None:
        self.changes: list[ControlChange] = []

    def record(self, data: dict[str, Any], received_at: float, step: int | None = None) -> None:
        self.changes.append(ControlChange.from_event_data(data, received_at, step))

    def mark(self) -> int:
        """A position to read later changes from (:meth:`since`)."""
        return len(self.changes)

    def since(self, mark: int) -> list[ControlChange]:
        return self.changes[mark:]

    def clear(self) -> None:
        self.changes.clear()

    @property
    def state(self) -> str | None:
        """The arbiter's state since the latest change (None: no change yet, or unnamed)."""
        return self.changes[-1].state if self.changes else None

    def policy_takeovers(self) -> list[str]:
        """Why the grasp policy took the robot, once per take-over (``manual``, ``switcher``),
        in order: every take-over the server announced, including one so brief that it ended
        before the operator looked."""
        triggers: list[str] = []
        previous: str | None = None
        for change in self.changes:
            if change.source == POLICY_SOURCE and previous != POLICY_SOURCE:
                triggers.append(change.trigger)
            previous = change.source
        return triggers


class HandOver(StrEnum):
    """How a hand-over to the grasp policy has gone so far."""

    NONE = "none"  # the policy has not taken the robot
    RUNNING = "running"  # the policy drives
    HELD = "held"  # it lifted the object: the hand holds, the operator drives the arm
    FAILED = "failed"  # it gave the robot back without the object (trigger failure:<reason>)
    TAKEN_OVER = "taken_over"  # the operator took the robot back (takeover:<how>)


@dataclass(frozen=True)
class HandOverStatus:
    outcome: HandOver
    trigger: str | None = None
    """The trigger of the change that decided ``outcome`` (``switcher``, ``failure:not_lifted``)."""
    started_trigger: str | None = None
    """Why the policy took the robot (``manual``: a request, ``switcher``: the switcher)."""


def hand_over_outcome(changes: list[ControlChange]) -> HandOverStatus:
    """The outcome of the first hand-over among ``changes`` (events after a mark)."""
    started: str | None = None
    for change in changes:
        if started is None:
            if change.source == POLICY_SOURCE:
                started = change.trigger
            continue
        if change.previous_state not in GRASP_STATES:
            continue  # e.g. a hold while the grasp is held: not the policy's answer
        if change.state in HELD_STATES:
            return HandOverStatus(HandOver.HELD, change.trigger, started)
        kind = trigger_kind(change.trigger)
        if kind is TriggerKind.TAKEOVER:
            return HandOverStatus(HandOver.TAKEN_OVER, change.trigger, started)
        if kind is TriggerKind.FAILURE:
            return HandOverStatus(HandOver.FAILED, change.trigger, started)
        # The policy stopped for another reason (a pause or disconnect holds the robot; the
        # episode ended): it is no longer running and did not lift.
        return HandOverStatus(HandOver.FAILED, change.trigger, started)
    if started is not None:
        return HandOverStatus(HandOver.RUNNING, None, started)
    return HandOverStatus(HandOver.NONE)


def _str_or_none(value: object) -> str | None:
    return value if isinstance(value, str) else None
