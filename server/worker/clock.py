"""Fixed-rate deadline scheduling for the control loop, with honest overrun accounting.

Tick k is due at ``t0 + k * period``. A tick whose work ends after the next tick's deadline is an
*overrun*; the loop then skips the slots it missed instead of bursting to catch up (a burst would
replay stale input and stamp steps with times that never happened), so the phase is preserved and
every step's real time is what the recording stamps.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable


class FixedRateClock:
    def __init__(
        self,
        rate_hz: float,
        *,
        now: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate must be a positive number of Hz, got {rate_hz}")
        self.period = 1.0 / rate_hz
        self._now, self._sleep = now, sleep
        self._t0 = now()
        self._index = 0
        self.overruns = 0
        """Ticks whose work ended after the next tick was due."""
        self.skipped = 0
        """Deadlines skipped because of overruns."""
        self.max_lateness_s = 0.0

    @property
    def deadline(self) -> float:
        """When the current tick was due."""
        return self._t0 + self._index * self.period

    def rebase(self) -> None:
        """Restart the schedule from now: used after work that is not a control step (an env
        reset takes a few control periods), so that it is not counted as loop overruns."""
        self._t0 = self._now()
        self._index = 0

    def wait_next(self) -> float:
        """Sleep until the next tick is due and return its due time (late: don't sleep)."""
        now = self._now()
        next_due = self._t0 + (self._index + 1) * self.period
        if now > next_due:
            self.overruns += 1
            self.max_lateness_s = max(self.max_lateness_s, now - next_due)
            behind = math.floor((now - self._t0) / self.period) - self._index
            self.skipped += behind - 1
            self._index += behind
            return self._t0 + self._index * self.period
        self._index += 1
        while (remaining := next_due - self._now()) > 0:
            self._sleep(remaining)
        return next_due
