"""Per-connection message rate limiting: a token bucket plus a violation timed from its first drop.

A client over the rate loses the excess messages (each dropped message is NOT answered, or the
answers would be a flood of their own). The rule, as ``docs/protocol.md`` ("Limits") states it:

- A **violation** starts at the first dropped message and lasts while drops keep coming less than
  a second apart; a whole second without a drop ends it (the count is forgiven).
- The client gets one ``rate_limited`` error at the violation's first drop, then at the first
  drop at least one second after the previous error: never two errors less than a second apart.
- The first drop at least `Limits.rate_violations_before_close` seconds after the violation
  started closes the connection with POLICY_VIOLATION (and a fatal ``rate_limited`` error).

So a sustained flood with the default of 3 gets errors 0, 1 and 2 s after its first dropped
message and the close at 3 s, whatever the phase of the clock. (Seconds used to be whole seconds
of the monotonic clock, so a flood starting late in one closed after a little over 2 s and got
two errors a fraction of a second apart.)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import Enum


class RateVerdict(Enum):
    ACCEPT = "accept"
    DROP = "drop"
    DROP_AND_WARN = "drop_and_warn"  # a drop the client is told about (at most one per second)
    CLOSE = "close"


class TokenBucket:
    def __init__(self, rate: float, burst: int, now: Callable[[], float] = time.monotonic) -> None:
        if rate <= 0 or burst < 1:
            raise ValueError("rate must be > 0 and burst >= 1")
        self.rate, self.burst, self._now = rate, float(burst), now
        self._tokens = float(burst)
        self._stamp = now()

    def take(self) -> bool:
        now = self._now()
        self._tokens = min(self.burst, self._tokens + (now - self._stamp) * self.rate)
        self._stamp = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


class RateGuard:
    FORGIVE_AFTER_S = 1.0
    """A gap this long between two drops ends the violation."""
    WARN_EVERY_S = 1.0
    """At most one ``rate_limited`` error per this many seconds."""

    def __init__(self, rate: float, burst: int, violations_before_close: int,
                 now: Callable[[], float] = time.monotonic) -> None:
        self._bucket = TokenBucket(rate, burst, now)
        self._now = now
        self._close_after_s = float(violations_before_close)
        self._started: float | None = None  # first drop of the current violation
        self._last_drop = -math.inf
        self._last_warning = -math.inf
        self.dropped = 0

    @property
    def violation_s(self) -> float:
        """How long the current violation has lasted, up to its latest drop (0 when none)."""
        return 0.0 if self._started is None else self._last_drop - self._started

    def check(self) -> RateVerdict:
        if self._bucket.take():
            return RateVerdict.ACCEPT
        now = self._now()
        self.dropped += 1
        if self._started is None or now - self._last_drop >= self.FORGIVE_AFTER_S:
            self._started = now  # a new violation
            self._last_warning = -math.inf
        self._last_drop = now
        if now - self._started >= self._close_after_s:
            return RateVerdict.CLOSE
        if now - self._last_warning >= self.WARN_EVERY_S:
            self._last_warning = now
            return RateVerdict.DROP_AND_WARN
        return RateVerdict.DROP
