"""The operator's link to the session: who is connected, with what device, and how fresh their
input is (the liveness signal the arbiter is fed every control step)."""

from __future__ import annotations

from protocol import HandInput
from server.arbiter import Signal
from server.worker.messages import OperatorPresence, OperatorSample
from server.worker.teleop import TeleopMapper

MIN_HAND_CONFIDENCE = 0.3
"""Hand samples tracked with less confidence hold the robot: a hand tracker that lost the hand
keeps extrapolating poses that nobody meant."""


class OperatorLink:
    def __init__(self, mapper: TeleopMapper, *, stale_s: float) -> None:
        self.mapper = mapper
        self.stale_s = stale_s
        self.connected = False
        self.connection_id = 0
        self.device_kind: str | None = None

    def update(self, presence: OperatorPresence) -> bool:
        """Apply a seat change; True when it is a new operator connection, which starts with
        the clutch open and nothing of the previous one's input."""
        new = False
        if presence.connected:
            if presence.connection_id != self.connection_id or not self.connected:
                self.mapper.forget_operator()
                new = True
            self.connection_id, self.connected = presence.connection_id, True
            if presence.device is not None:
                self.device_kind = presence.device.kind
                self.mapper.set_device_frame(presence.device.frame)
        elif presence.connection_id == self.connection_id:
            self.connected = False
            self.mapper.forget_operator()
        return new

    def liveness(self, sample: OperatorSample | None, now: float) -> Signal:
        """How the operator's input stands at `now` (one of `server.arbiter.LIVENESS_SIGNALS`)."""
        if not self.connected:
            return Signal.OPERATOR_LEFT
        if sample is None:
            return Signal.NO_INPUT
        if now - sample.received_at > self.stale_s:
            return Signal.INPUT_STALE
        message = sample.message
        if isinstance(message, HandInput) and message.confidence < MIN_HAND_CONFIDENCE:
            return Signal.TRACKING_LOST
        return Signal.INPUT_FRESH
