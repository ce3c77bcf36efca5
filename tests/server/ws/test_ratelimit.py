"""Token bucket and the seconds-in-violation rule."""

from __future__ import annotations

from server.ws.ratelimit import RateGuard, RateVerdict, TokenBucket


class ManualTime:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_bucket_allows_the_burst_then_the_rate() -> None:
    time = ManualTime()
    bucket = TokenBucket(rate=10.0, burst=5, now=time)
    assert [bucket.take() for _ in range(6)] == [True] * 5 + [False]
    time.now += 0.1  # one token back
    assert bucket.take() and not bucket.take()
    time.now += 100.0  # refills to the burst, no more
    assert sum(bucket.take() for _ in range(10)) == 5


def test_guard_warns_once_per_second_and_closes_after_consecutive_seconds() -> None:
    time = ManualTime()
    guard = RateGuard(rate=1.0, burst=1, violations_before_close=3, now=time)
    assert guard.check() is RateVerdict.ACCEPT
    assert guard.check() is RateVerdict.DROP_AND_WARN
    assert guard.check() is RateVerdict.DROP  # same second: no second warning
    time.now += 1.0
    assert guard.check() is RateVerdict.ACCEPT  # a token came back
    assert guard.check() is RateVerdict.DROP_AND_WARN
    time.now += 1.0
    guard.check()
    assert guard.check() is RateVerdict.CLOSE
    assert guard.dropped >= 4


def test_a_quiet_second_forgives_the_violations() -> None:
    time = ManualTime()
    guard = RateGuard(rate=1.0, burst=1, violations_before_close=2, now=time)
    guard.check()
    assert guard.check() is RateVerdict.DROP_AND_WARN
    time.now += 2.0  # a whole second with no drop in between
    guard.check()
    assert guard.check() is RateVerdict.DROP_AND_WARN
    assert guard.consecutive_violation_seconds == 1
