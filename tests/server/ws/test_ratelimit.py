"""Token bucket and the violation rule of docs/protocol.md ("Limits"), on a hand-driven clock.

Times are multiples of 1/256 s, exact in binary floating point, so every boundary below is hit
exactly (no test depends on rounding).
"""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from server.ws.ratelimit import RateGuard, RateVerdict, TokenBucket

TICK = 1 / 256


class ManualTime:
    def __init__(self, start: float = 1000.0) -> None:
        self.now = start

    def __call__(self) -> float:
        return self.now


def flood(guard: RateGuard, time: ManualTime, seconds: float, every: float = TICK
          ) -> list[tuple[float, RateVerdict]]:
    """One message every `every` seconds for `seconds` (or until the guard closes)."""
    verdicts = []
    end = time.now + seconds
    while time.now < end:
        verdict = guard.check()
        verdicts.append((time.now, verdict))
        if verdict is RateVerdict.CLOSE:
            break
        time.now += every
    return verdicts


def first_drop(verdicts: list[tuple[float, RateVerdict]]) -> float:
    return next(t for t, v in verdicts if v is not RateVerdict.ACCEPT)


def test_bucket_allows_the_burst_then_the_rate() -> None:
    time = ManualTime()
    bucket = TokenBucket(rate=10.0, burst=5, now=time)
    assert [bucket.take() for _ in range(6)] == [True] * 5 + [False]
    time.now += 0.125  # a token and a quarter back
    assert bucket.take() and not bucket.take()
    time.now += 100.0  # refills to the burst, no more
    assert sum(bucket.take() for _ in range(10)) == 5


def _check_sustained_flood(start: float, close_after: int) -> None:
    time = ManualTime(start)
    guard = RateGuard(rate=10.0, burst=5, violations_before_close=close_after, now=time)
    verdicts = flood(guard, time, seconds=10)  # 256 messages/s against 10/s
    t0 = first_drop(verdicts)
    warnings = [t - t0 for t, v in verdicts if v is RateVerdict.DROP_AND_WARN]
    closes = [t - t0 for t, v in verdicts if v is RateVerdict.CLOSE]
    assert warnings == [float(i) for i in range(close_after)]  # one error a second, from 0
    assert closes == [float(close_after)]  # the close comes N seconds after the first drop
    assert guard.violation_s == close_after


def test_a_sustained_flood_is_warned_each_second_and_closed_after_n_seconds() -> None:
    # The clock's phase does not matter: a flood starting just before a whole second used to be
    # closed a little over N-1 seconds later, with two warnings a fraction of a second apart.
    for start in (1000.0, 1000.25, 1000.5, 1000.0 + 255 * TICK):
        for close_after in (1, 2, 3):
            _check_sustained_flood(start, close_after)


def test_drops_less_than_a_second_apart_keep_the_violation_going() -> None:
    time = ManualTime()
    guard = RateGuard(rate=2.0, burst=1, violations_before_close=3, now=time)
    assert guard.check() is RateVerdict.ACCEPT
    assert guard.check() is RateVerdict.DROP_AND_WARN  # t0 = 1000
    assert guard.check() is RateVerdict.DROP  # the same instant: no second error
    verdicts = []
    for _ in range(6):  # a quiet 0.5 s then two messages: the token that came back, one drop
        time.now += 0.5
        verdicts.append((guard.check(), guard.check()))
    # Drops at 1000.5, 1001.0, ... 1003.0: errors at 1001 and 1002, the close at 1003.
    assert [v[1] for v in verdicts] == [RateVerdict.DROP, RateVerdict.DROP_AND_WARN,
                                        RateVerdict.DROP, RateVerdict.DROP_AND_WARN,
                                        RateVerdict.DROP, RateVerdict.CLOSE]
    assert guard.dropped == 8


def test_a_drop_free_second_forgives_and_the_count_starts_again() -> None:
    time = ManualTime()
    guard = RateGuard(rate=10.0, burst=5, violations_before_close=3, now=time)
    before = flood(guard, time, seconds=2.5)
    assert RateVerdict.CLOSE not in {v for _, v in before}
    time.now += 1.0  # a whole second without a message, so without a drop
    again = flood(guard, time, seconds=10)
    t0 = first_drop(again)  # (once the bucket's refill is spent)
    # Timed from the new first drop: had the old violation gone on, the close would have come
    # half a second into this flood.
    assert [t - t0 for t, v in again if v is RateVerdict.DROP_AND_WARN] == [0.0, 1.0, 2.0]
    assert [t - t0 for t, v in again if v is RateVerdict.CLOSE] == [3.0]


def test_occasional_bursts_get_one_error_each_and_are_never_closed() -> None:
    time = ManualTime()
    guard = RateGuard(rate=10.0, burst=5, violations_before_close=2, now=time)
    for _ in range(10):  # 0.5 s over the rate, then 2 s quiet (the bucket refills)
        burst = flood(guard, time, seconds=0.5)
        assert [v for _, v in burst].count(RateVerdict.DROP_AND_WARN) == 1
        assert RateVerdict.CLOSE not in {v for _, v in burst}
        time.now += 2.0


@settings(max_examples=200, derandomize=True, database=None, deadline=None)
@given(st.lists(st.integers(0, 6) | st.integers(0, 400), min_size=1, max_size=600),
       st.integers(1, 3))
def test_any_arrival_pattern_keeps_the_documented_promises(gaps: list[int], close_after: int
                                                           ) -> None:
    """Errors are never less than a second apart; a close comes only after `close_after` seconds
    of drops with no drop-free second between them, and it is the last verdict."""
    time = ManualTime()
    guard = RateGuard(rate=20.0, burst=3, violations_before_close=close_after, now=time)
    drops: list[float] = []
    last_warning = None
    for gap in gaps:
        time.now += gap * TICK
        verdict = guard.check()
        if verdict is RateVerdict.ACCEPT:
            continue
        if drops and time.now - drops[-1] >= 1.0:
            drops = []  # forgiven
        drops.append(time.now)
        if verdict is RateVerdict.DROP_AND_WARN:
            assert last_warning is None or time.now - last_warning >= 1.0
            last_warning = time.now
        elif verdict is RateVerdict.CLOSE:
            assert time.now - drops[0] >= close_after
            return
        assert time.now - drops[0] < close_after  # not closed yet means not due yet
        if len(drops) == 1:
            assert verdict is RateVerdict.DROP_AND_WARN  # every violation is announced
