"""The loop's health: tick durations, input-to-actuation latency, counters, the periodic report.

Latency is measured once per operator sample, at its first actuation: the latest-wins mailbox
hands the same sample to every tick until a newer one arrives, and only the first of those ticks
is when the operator's input reached the robot. Statistics keep a bounded window, so a long
session costs the same per report as a short one.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Collection
from dataclasses import dataclass

import numpy as np

from server.worker.clock import FixedRateClock
from server.worker.episode import Episode
from server.worker.messages import LoopReport, OperatorSample

REPORT_INTERVAL_S = 1.0
STATS_WINDOW = 4096


def percentile(values: Collection[float], q: float) -> float | None:
    return float(np.percentile(np.fromiter(values, float), q)) if values else None


@dataclass(frozen=True)
class PolicyTimings:
    """The policies' own cost, for the report: switcher inference per step, grasp plans."""

    switcher_ms: Collection[float]
    plan_ms: Collection[float]


class LoopMetrics:
    def __init__(self, now: Callable[[], float]) -> None:
        self._now = now
        self.ticks = 0
        self.steps = 0
        """Physics steps taken (ticks between episodes or while paused take none)."""
        self.sim_errors = 0
        """Operator input the teleop mapping could not apply (e.g. an IK failure)."""
        self.latency_ms: float | None = None
        """Of the last step: its input's first actuation, else None."""
        self.input_age_ms: float | None = None
        """Of the last step: how old the input it applied was."""
        self.coalesced_samples: Callable[[], int] = lambda: 0
        self._applied_key: tuple[int, int] | None = None  # (connection, seq) already measured
        self._latencies: deque[float] = deque(maxlen=STATS_WINDOW)
        self._tick_ms: deque[float] = deque(maxlen=STATS_WINDOW)
        self._skip_tick = False
        self._last_report = now()

    def forget_sample(self) -> None:
        """A new episode or a new connection: the next sample's first actuation counts anew."""
        self._applied_key = None

    def measure(self, connection_id: int, applied: OperatorSample | None,
                actuated_at: float) -> None:
        """The step just taken actuated `applied` (None: nobody's input) at `actuated_at`."""
        self.latency_ms = None
        self.input_age_ms = None
        if applied is None:
            return
        self.input_age_ms = (actuated_at - applied.received_at) * 1000.0
        key = (connection_id, applied.message.seq)
        if key != self._applied_key:  # first actuation of this sample: that is the latency
            self._applied_key = key
            self.latency_ms = self.input_age_ms
            self._latencies.append(self.latency_ms)

    def skip_tick(self) -> None:
        """This tick reset the env: not a control step, so its duration is not a tick's."""
        self._skip_tick = True

    def tick_done(self, started: float) -> None:
        self.ticks += 1
        if not self._skip_tick:
            self._tick_ms.append((self._now() - started) * 1000.0)
        self._skip_tick = False

    def report_due(self) -> bool:
        """Whether a report is due (one a second); the caller sends one, then `reported`."""
        return self._now() - self._last_report >= REPORT_INTERVAL_S

    def reported(self) -> None:
        self._last_report = self._now()

    def report(self, clock: FixedRateClock, policies: PolicyTimings | None,
               episode: Episode | None) -> LoopReport:
        """`episode`: the one in progress, if any."""
        return LoopReport(
            ticks=self.ticks, steps=self.steps, overruns=clock.overruns,
            max_lateness_ms=clock.max_lateness_s * 1000.0,
            tick_ms_p50=percentile(self._tick_ms, 50) or 0.0,
            tick_ms_p99=percentile(self._tick_ms, 99) or 0.0,
            latency_ms_p50=percentile(self._latencies, 50),
            latency_ms_p99=percentile(self._latencies, 99),
            coalesced_samples=self.coalesced_samples(),
            switcher_ms_p50=percentile(policies.switcher_ms, 50) if policies else None,
            switcher_ms_p99=percentile(policies.switcher_ms, 99) if policies else None,
            grasp_plan_ms_max=max(policies.plan_ms) if policies and policies.plan_ms else None,
            episode=episode.index if episode is not None else None,
            episode_steps=episode.steps if episode is not None else 0,
        )
