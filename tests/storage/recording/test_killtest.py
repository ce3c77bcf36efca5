"""kill -9 of a real recording process loses at most about one second of steps."""

from __future__ import annotations

from pathlib import Path

import pytest

from storage.recording.killtest import run

#: The contract of issue 4: a kill loses at most about one second of steps.
MAX_LOSS_S = 1.0


def _check(report_rounds: list) -> None:
    for r in report_rounds:
        assert r.submitted > 0
        assert r.contiguous, "recovered steps must be a clean prefix"
        assert 0 <= r.lost and r.lost_s <= MAX_LOSS_S, r


def test_three_kills_lose_under_a_second(tmp_path: Path) -> None:
    report = run(3, hz=100.0, min_alive_s=0.5, max_alive_s=1.2, seed=1, workdir=tmp_path)
    _check(report.rounds)


@pytest.mark.slow
def test_twenty_kills_lose_under_a_second(tmp_path: Path) -> None:
    report = run(20, hz=100.0, seed=2, workdir=tmp_path)
    _check(report.rounds)
    assert report.as_dict()["all_contiguous"] is True
