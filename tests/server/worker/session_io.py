"""The worker's two ends in tests: an outlet that keeps what the worker sends, and an operator
that builds samples and intents the way the server forwards them."""

from __future__ import annotations

import time
from typing import TypeVar

from protocol import ControllerInput, Intent, Pose, State
from server.worker.events import ControlChanged, WorkerEvent
from server.worker.messages import OperatorIntent, OperatorSample, StateUpdate, WorkerMessage

E = TypeVar("E", bound=WorkerEvent)


class Collector:
    """The outlet: keeps what the worker would send to the server."""

    def __init__(self) -> None:
        self.messages: list[WorkerMessage] = []

    def send(self, message: WorkerMessage, coalesce: str | None = None) -> None:
        self.messages.append(message)

    def events(self, kind: type[E]) -> list[E]:
        return [m for m in self.messages if isinstance(m, kind)]

    def controls(self) -> list[ControlChanged]:
        return self.events(ControlChanged)

    def last_state(self) -> State:
        return next(m.state for m in reversed(self.messages) if isinstance(m, StateUpdate))


class Operator:
    """Builds samples the way the server forwards them (stamped at receive)."""

    def __init__(self) -> None:
        self.seq = 0

    def controller(self, p: list[float], grip: float = 1.0, trigger: float = 0.0,
                   age_s: float = 0.0, q: list[float] | None = None) -> OperatorSample:
        """A controller at `p` (tracking frame), turned by `q` (wxyz; None: not turned)."""
        self.seq += 1
        pose = Pose(p=p) if q is None else Pose(p=p, q=q)
        message = ControllerInput(seq=self.seq, t=float(self.seq), pose=pose, grip=grip,
                                  trigger=trigger)
        return OperatorSample(message, time.monotonic() - age_s)

    def intent(self, kind: str) -> OperatorIntent:
        self.seq += 1
        return OperatorIntent(Intent(seq=self.seq, t=0.0, intent=kind), time.monotonic())
