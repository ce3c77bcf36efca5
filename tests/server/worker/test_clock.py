"""FixedRateClock: deadlines on a fixed grid, overruns counted, missed slots skipped."""

from __future__ import annotations

import pytest

from server.worker.clock import FixedRateClock


class ManualTime:
    """A clock the test advances; `sleep` advances it exactly (a perfect sleeper)."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.slept.append(seconds)
        self.now += seconds


def test_ticks_land_on_the_grid_whatever_the_work_takes() -> None:
    time = ManualTime()
    clock = FixedRateClock(20.0, now=time, sleep=time.sleep)
    for work in (0.010, 0.030, 0.001, 0.049):
        time.now += work
        due = clock.wait_next()
        assert time.now == pytest.approx(due)
    assert time.now == pytest.approx(100.0 + 4 * 0.05)
    assert clock.overruns == 0


def test_an_overrun_is_counted_and_missed_slots_are_skipped_not_replayed() -> None:
    time = ManualTime()
    clock = FixedRateClock(20.0, now=time, sleep=time.sleep)
    time.now += 0.130  # work of one tick took 2.6 periods
    due = clock.wait_next()
    assert clock.overruns == 1 and clock.skipped == 1
    assert due == pytest.approx(100.10)  # the tick due at 0.10 starts late; 0.05 was skipped
    assert clock.max_lateness_s == pytest.approx(0.08)
    time.now += 0.010
    assert clock.wait_next() == pytest.approx(100.15)  # back on the grid, phase kept
    assert clock.overruns == 1


def test_rebase_restarts_the_grid() -> None:
    time = ManualTime()
    clock = FixedRateClock(10.0, now=time, sleep=time.sleep)
    time.now += 0.5  # e.g. an env reset
    clock.rebase()
    assert clock.wait_next() == pytest.approx(100.6) and clock.overruns == 0


@pytest.mark.parametrize("rate", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_rates_are_refused(rate: float) -> None:
    with pytest.raises(ValueError, match="positive"):
        FixedRateClock(rate)
