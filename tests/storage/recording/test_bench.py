"""The recorder benchmark runs and reports consistent figures (numbers themselves not asserted)."""

from __future__ import annotations

from storage.recording.bench import measure


def test_two_sessions_report_throughput_without_drops() -> None:
    result = measure(sessions=2, steps=60)
    assert result["sessions"] == 2 and result["dropped"] == 0
    assert result["steps_per_s_total"] > 0 and result["bytes_per_step"] > 512 * 12 * 0.5
    assert 0 < result["write_us_p50"] <= result["write_us_p99_max"]
