import pytest

from clients.session import RoundTripSamples
from clients.session.stats import percentile


def test_nearest_rank_percentiles() -> None:
    values = [float(v) for v in range(1, 101)]
    assert percentile(values, 50) == 50.0
    assert percentile(values, 99) == 99.0
    assert percentile(values, 100) == 100.0
    assert percentile([7.0], 1) == 7.0
    with pytest.raises(ValueError):
        percentile([], 50)


def test_samples_are_bounded_and_reject_impossible_values() -> None:
    samples = RoundTripSamples(capacity=3)
    for value in (0.001, -0.5, float("nan"), 0.002, 0.003, 0.004):
        samples.add(value)
    assert samples.values() == [0.002, 0.003, 0.004]
    summary = samples.summary()
    assert summary.count == 3 and summary.p50_ms == pytest.approx(3.0)
    assert summary.max_ms == pytest.approx(4.0)
    assert RoundTripSamples().summary().p99_ms is None
    with pytest.raises(ValueError):
        RoundTripSamples(capacity=0)
