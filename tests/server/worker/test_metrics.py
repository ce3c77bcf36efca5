"""LoopMetrics: latency at each sample's first actuation, tick statistics, the loop report."""

from __future__ import annotations

import pytest

from protocol import ControllerInput, Pose
from server.worker.clock import FixedRateClock
from server.worker.episode import Episode
from server.worker.messages import OperatorSample
from server.worker.metrics import LoopMetrics, PolicyTimings


class FakeTime:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def sample(seq: int, received_at: float) -> OperatorSample:
    return OperatorSample(ControllerInput(seq=seq, t=0.0, pose=Pose(p=[0, 0, 0])), received_at)


def test_latency_is_the_first_actuation_of_each_sample() -> None:
    metrics = LoopMetrics(FakeTime())
    first = sample(1, received_at=10.0)
    metrics.measure(1, first, actuated_at=10.004)
    assert metrics.latency_ms == pytest.approx(4.0) and metrics.input_age_ms == pytest.approx(4.0)
    metrics.measure(1, first, actuated_at=10.054)  # the same (latest) sample, one tick later
    assert metrics.latency_ms is None and metrics.input_age_ms == pytest.approx(54.0)
    metrics.measure(1, None, actuated_at=10.1)  # a hold: nobody's input
    assert metrics.latency_ms is None and metrics.input_age_ms is None
    metrics.measure(2, first, actuated_at=10.006)  # the same seq from a new connection counts
    assert metrics.latency_ms == pytest.approx(6.0)
    metrics.forget_sample()  # a new episode: so does the same sample again
    metrics.measure(2, first, actuated_at=10.008)
    assert metrics.latency_ms == pytest.approx(8.0)


def test_the_report_summarises_ticks_latency_and_the_running_episode() -> None:
    now = FakeTime()
    metrics = LoopMetrics(now)
    clock = FixedRateClock(20.0, now=now)
    for i, tick_ms in enumerate([2.0, 4.0, 6.0]):
        started = now.t
        now.t += tick_ms / 1000.0
        metrics.measure(1, sample(i + 1, now.t - 0.01), actuated_at=now.t)
        metrics.tick_done(started)
    started = now.t
    metrics.skip_tick()  # an env reset: not a control step
    now.t += 0.5
    metrics.tick_done(started)
    metrics.steps = 3
    episode = Episode(2, seed=7, steps=3)
    report = metrics.report(clock, None, episode)
    assert (report.ticks, report.steps, report.episode, report.episode_steps) == (4, 3, 2, 3)
    assert report.tick_ms_p50 == pytest.approx(4.0) and report.tick_ms_p99 < 6.0 + 1e-6
    assert report.latency_ms_p50 == pytest.approx(10.0)
    assert report.switcher_ms_p50 is None and report.grasp_plan_ms_max is None
    between = metrics.report(clock, PolicyTimings([1.0, 3.0], [12.0, 30.0]), None)
    assert (between.episode, between.episode_steps) == (None, 0)
    assert between.switcher_ms_p50 == pytest.approx(2.0) and between.grasp_plan_ms_max == 30.0
    assert metrics.report(clock, PolicyTimings([], []), None).switcher_ms_p50 is None


def test_a_report_is_due_once_a_second() -> None:
    now = FakeTime()
    metrics = LoopMetrics(now)
    now.t += 0.99
    assert not metrics.report_due()
    now.t += 0.01
    assert metrics.report_due()
    metrics.reported()
    assert not metrics.report_due()
