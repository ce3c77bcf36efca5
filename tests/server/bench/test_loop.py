"""`tandem bench loop`: its real-time criterion and its command line (the run itself is a
benchmark, not a test: see docs/benchmarks.md)."""

from __future__ import annotations

import pytest

from server.bench.loop import LATENCY_SLACK_MS, REALTIME_RATE_FRACTION, Window
from server.cli import build_parser


def window(steps: int, p99_ms: float | None) -> Window:
    return Window(rate_hz=30.0, seconds=10.0, steps=steps, overruns=0,
                  latency={"p99_ms": p99_ms}, round_trip={}, control_hz=20.0)


@pytest.mark.parametrize(("steps", "p99", "realtime"), [
    (200, 40.0, True),
    (int(200 * REALTIME_RATE_FRACTION), 50.0 + LATENCY_SLACK_MS, True),  # both at the limit
    (int(200 * REALTIME_RATE_FRACTION) - 1, 40.0, False),  # the loop fell behind
    (200, 50.0 + LATENCY_SLACK_MS + 0.1, False),  # too late
    (200, None, False),  # nothing was actuated at all
])
def test_realtime_needs_the_control_rate_and_bounded_latency(steps: int, p99: float | None,
                                                             realtime: bool) -> None:
    assert window(steps, p99).realtime() is realtime


def test_the_loop_benchmark_is_a_bench_subcommand() -> None:
    args = build_parser().parse_args(["bench", "loop", "--rates", "30,90", "--max-sessions", "4",
                                      "--json"])
    assert args.func.__module__ == "server.bench.loop"
    assert (args.rates, args.max_sessions, args.json) == ("30,90", 4, True)
