"""Per-connection message rate limiting: a token bucket plus a count of seconds in violation.

A client over the rate loses the excess messages (each dropped message is NOT answered, or the
answers would be a flood of their own); it gets one ``rate_limited`` error per second of
violation, and after `Limits.rate_violations_before_close` consecutive such seconds the
connection is closed with POLICY_VIOLATION. A second without drops forgives the count.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from enum import Enum


class RateVerdict(Enum):
    ACCEPT = "accept"
    DROP = "drop"
    DROP_AND_WARN = "drop_and_warn"  # first drop in this second: tell the client once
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
    def __init__(self, rate: float, burst: int, violations_before_close: int,
                 now: Callable[[], float] = time.monotonic) -> None:
        self._bucket = TokenBucket(rate, burst, now)
        self._now = now
        self._limit = violations_before_close
        self._violation_second: int | None = None  # the last whole second with a drop
        self.consecutive_violation_seconds = 0
        self.dropped = 0

    def check(self) -> RateVerdict:
        if self._bucket.take():
            return RateVerdict.ACCEPT
        self.dropped += 1
        second = math.floor(self._now())
        if second == self._violation_second:
            return RateVerdict.DROP
        if self._violation_second is not None and second == self._violation_second + 1:
            self.consecutive_violation_seconds += 1
        else:
            self.consecutive_violation_seconds = 1
        self._violation_second = second
        if self.consecutive_violation_seconds >= self._limit:
            return RateVerdict.CLOSE
        return RateVerdict.DROP_AND_WARN
