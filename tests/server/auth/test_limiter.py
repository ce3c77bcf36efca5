"""Bad keys per address: refused past the limit until the oldest failure leaves the window."""

from __future__ import annotations

from server.auth.limiter import FailureLimiter


def test_past_the_limit_an_address_waits_for_its_oldest_failure() -> None:
    now = [0.0]
    limiter = FailureLimiter(3, 60.0, clock=lambda: now[0])
    for second in (0.0, 10.0, 20.0):
        now[0] = second
        assert limiter.retry_after("10.0.0.1") is None
        limiter.failed("10.0.0.1")
    assert limiter.retry_after("10.0.0.1") == 40  # the first failure leaves at 60 s
    assert limiter.retry_after("10.0.0.2") is None  # other addresses are not affected
    now[0] = 59.5
    assert limiter.retry_after("10.0.0.1") == 1
    now[0] = 60.0
    assert limiter.retry_after("10.0.0.1") is None  # one slot free again
    limiter.failed("10.0.0.1")
    assert limiter.retry_after("10.0.0.1") == 10
    now[0] = 200.0
    assert limiter.retry_after("10.0.0.1") is None


def test_memory_is_bounded_stalest_address_first() -> None:
    now = [0.0]
    limiter = FailureLimiter(1, 60.0, max_addresses=2, clock=lambda: now[0])
    for address in ("a", "b", "c"):
        limiter.failed(address)
    assert limiter.retry_after("a") is None  # forgotten
    assert limiter.retry_after("b") is not None and limiter.retry_after("c") is not None
