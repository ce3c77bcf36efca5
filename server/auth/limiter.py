"""Brute force: a client address that sends too many bad API keys is refused for a while.

At most ``limit`` bad keys (malformed, unknown or revoked) per address in a sliding window of
``window_s`` seconds; past that, every request of that address that carries a key is answered
429 with ``Retry-After`` until its oldest failure leaves the window, and its keys are not even
looked at, so guessing gets no answer at all. A request without a key is no guess and does not
count. The address is the TCP peer as uvicorn reports it (behind a reverse proxy, the proxy's,
unless uvicorn is told to trust its ``X-Forwarded-For``).

Memory is bounded: at most ``max_addresses`` addresses are tracked, the stalest forgotten first.
"""

from __future__ import annotations

import math
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable

WINDOW_S = 60.0
MAX_ADDRESSES = 10_000


class FailureLimiter:
    def __init__(self, limit: int, window_s: float = WINDOW_S, *,
                 max_addresses: int = MAX_ADDRESSES,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.limit = limit
        self.window_s = window_s
        self.max_addresses = max_addresses
        self._clock = clock
        self._failures: OrderedDict[str, deque[float]] = OrderedDict()
        self._lock = threading.Lock()

    def retry_after(self, address: str) -> int | None:
        """Whole seconds until this address may try again, or None when it may now."""
        with self._lock:
            failures = self._recent(address, self._clock())
            if failures is None or len(failures) < self.limit:
                return None
            wait = failures[0] + self.window_s - self._clock()
            return max(1, math.ceil(wait))

    def failed(self, address: str) -> None:
        with self._lock:
            now = self._clock()
            failures = self._recent(address, now)
            if failures is None:
                failures = self._failures[address] = deque()
                while len(self._failures) > self.max_addresses:
                    self._failures.popitem(last=False)
            self._failures.move_to_end(address)
            failures.append(now)
            while len(failures) > self.limit:  # more than the limit is never needed
                failures.popleft()

    def _recent(self, address: str, now: float) -> deque[float] | None:
        failures = self._failures.get(address)
        if failures is None:
            return None
        while failures and failures[0] <= now - self.window_s:
            failures.popleft()
        if not failures:
            del self._failures[address]
            return None
        return failures
