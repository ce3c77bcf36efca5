"""Round-trip statistics a client measures on its own clock.

Two round trips are measured, because they answer different questions:

- ``ping``: protocol ``ping`` -> ``pong``. Network plus the server's event loop; what a user
  means by "latency to the server".
- ``input``: an input's client time ``t`` -> the first ``state`` that echoes it. Network plus
  waiting for the next control step plus actuation; what an operator feels as lag between moving
  and seeing the robot move. It is at least the ping RTT and at most about one control period more.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class Percentiles:
    count: int
    p50_ms: float | None
    p90_ms: float | None
    p99_ms: float | None
    max_ms: float | None

    def as_dict(self) -> dict[str, float | int | None]:
        return {"count": self.count, "p50_ms": self.p50_ms, "p90_ms": self.p90_ms,
                "p99_ms": self.p99_ms, "max_ms": self.max_ms}


def percentile(sorted_values: list[float], q: float) -> float:
    """Nearest-rank percentile of an ascending list (``q`` in [0, 100])."""
    if not sorted_values:
        raise ValueError("percentile of an empty list")
    rank = max(1, math.ceil(q / 100.0 * len(sorted_values)))
    return sorted_values[rank - 1]


class RoundTripSamples:
    """A bounded window of round-trip times in seconds; old samples fall out."""

    def __init__(self, capacity: int = 10_000) -> None:
        if capacity < 1:
            raise ValueError("capacity must be >= 1")
        self._samples: deque[float] = deque(maxlen=capacity)

    def add(self, seconds: float) -> None:
        # A negative or non-finite RTT means a clock the sender did not own; never record it.
        if math.isfinite(seconds) and seconds >= 0.0:
            self._samples.append(seconds)

    def extend(self, other: RoundTripSamples) -> None:
        for value in other.values():
            self.add(value)

    def values(self) -> list[float]:
        return list(self._samples)

    def __len__(self) -> int:
        return len(self._samples)

    def summary(self) -> Percentiles:
        ordered = sorted(self._samples)
        if not ordered:
            return Percentiles(0, None, None, None, None)
        ms = [v * 1000.0 for v in ordered]
        return Percentiles(len(ms), percentile(ms, 50), percentile(ms, 90), percentile(ms, 99),
                           ms[-1])


@dataclass
class ClientStats:
    """Counters and round trips of one :class:`~clients.session.client.SessionClient`."""

    ping_rtt: RoundTripSamples
    input_rtt: RoundTripSamples
    server_latency: RoundTripSamples
    """Server receive -> actuation latency the server reports in ``State.timing`` (seconds)."""
    sent: int = 0
    received: int = 0
    text_frames: int = 0
    """Frames received as WebSocket text (JSON)."""
    binary_frames: int = 0
    """Frames received as WebSocket binary (the compact encoding)."""
    states: int = 0
    dropped_while_disconnected: int = 0
    events_dropped: int = 0
    server_errors: int = 0
    resumes: int = 0

    @classmethod
    def empty(cls) -> ClientStats:
        return cls(RoundTripSamples(), RoundTripSamples(), RoundTripSamples())
