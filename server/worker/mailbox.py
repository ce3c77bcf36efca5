"""The worker's inbox: the latest operator sample wins, everything else is kept in order.

A reader thread delivers messages as they arrive; the control loop takes a snapshot once per step.
Holding one sample instead of a queue is what keeps latency bounded when an operator streams
faster than the control rate (avp_stream's lesson: conflate to the latest message).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

from server.worker.messages import (
    Command,
    OperatorIntent,
    OperatorPresence,
    OperatorSample,
    PolicyUpdate,
)


@dataclass
class MailboxBatch:
    """What arrived since the previous `take`, plus the latest sample (which is kept)."""

    sample: OperatorSample | None
    intents: list[OperatorIntent] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    presence: list[OperatorPresence] = field(default_factory=list)
    server_gone: bool = False
    policies: list[PolicyUpdate] = field(default_factory=list)
    """Newly promoted policy versions, for the mode to load for its next episode."""


class InputMailbox:
    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._sample: OperatorSample | None = None
        self._sample_seen = True
        self._intents: list[OperatorIntent] = []
        self._commands: list[Command] = []
        self._presence: list[OperatorPresence] = []
        self._server_gone = False
        self._policies: list[PolicyUpdate] = []
        self._wakeup = threading.Event()
        self.replaced_samples = 0
        """Samples overwritten before the loop saw them (an operator streaming above the
        control rate)."""

    def deliver(self, message: object) -> None:
        """Called from the reader thread for every message from the server."""
        with self._lock:
            if isinstance(message, OperatorSample):
                if self._sample is not None and not self._sample_seen:
                    self.replaced_samples += 1
                self._sample, self._sample_seen = message, False
            elif isinstance(message, OperatorIntent):
                self._intents.append(message)
            elif isinstance(message, Command):
                self._commands.append(message)
                self._wakeup.set()
            elif isinstance(message, OperatorPresence):
                self._presence.append(message)
                if not message.connected:
                    self._sample = None  # a new connection must not inherit the old one's pose
            elif isinstance(message, PolicyUpdate):
                self._policies.append(message)
            else:
                raise TypeError(f"unexpected message for a worker: {type(message).__name__}")

    def mark_server_gone(self) -> None:
        with self._lock:
            self._server_gone = True
        self._wakeup.set()

    def take(self) -> MailboxBatch:
        with self._lock:
            batch = MailboxBatch(
                self._sample, self._intents, self._commands, self._presence, self._server_gone,
                self._policies,
            )
            self._sample_seen = True
            self._intents, self._commands, self._presence, self._policies = [], [], [], []
            self._wakeup.clear()
            return batch

    def wait(self, timeout: float) -> None:
        """Sleep up to `timeout`, waking early for a command (used while no episode runs)."""
        self._wakeup.wait(timeout)
