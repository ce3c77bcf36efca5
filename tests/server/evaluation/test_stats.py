"""Interval estimates against independent oracles (scipy's binomtest, direct computation)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as scipy_stats

from server.evaluation.errors import EvaluationError
from server.evaluation.stats import (
    mean_interval,
    paired_ratio_interval,
    ratio_interval,
    wilson_interval,
)


@pytest.mark.parametrize(("k", "n"), [(0, 10), (3, 10), (10, 10), (17, 30), (1, 1)])
def test_wilson_matches_scipy(k: int, n: int) -> None:
    ours = wilson_interval(k, n)
    theirs = scipy_stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert ours.estimate == pytest.approx(k / n)
    assert ours.low == pytest.approx(theirs.low, abs=1e-9)
    assert ours.high == pytest.approx(theirs.high, abs=1e-9)


def test_wilson_rejects_impossible_counts_and_is_empty_without_trials() -> None:
    with pytest.raises(EvaluationError):
        wilson_interval(4, 3)
    assert wilson_interval(0, 0).estimate is None


def test_mean_interval_is_the_t_interval() -> None:
    values = [10.0, 12.0, 11.5, 9.0, 14.0]
    got = mean_interval(values)
    low, high = scipy_stats.t.interval(0.95, len(values) - 1, loc=np.mean(values),
                                       scale=scipy_stats.sem(values))
    assert got.estimate == pytest.approx(np.mean(values))
    assert (got.low, got.high) == (pytest.approx(low), pytest.approx(high))
    assert mean_interval([3.0]).low is None and mean_interval([]).estimate is None


def test_ratio_interval_brackets_the_ratio_and_reproduces() -> None:
    rng = np.random.default_rng(1)
    fast, slow = rng.normal(10, 1, 30), rng.normal(20, 2, 30)
    got = ratio_interval(fast, slow)
    assert got.estimate == pytest.approx(fast.mean() / slow.mean())
    assert got.low < got.estimate < got.high
    assert 0.4 < got.low and got.high < 0.6  # the truth is 0.5
    assert ratio_interval(fast, slow) == got  # a fixed generator: the report reproduces
    assert ratio_interval([], slow).estimate is None


def test_paired_ratio_is_a_ratio_of_sums_resampling_pairs_together() -> None:
    ratio = paired_ratio_interval([10.0, 20.0, 30.0], [1.0, 0.0, 1.0])
    assert ratio.estimate == pytest.approx(30.0)
    assert ratio.low <= ratio.estimate <= ratio.high
    assert paired_ratio_interval([5.0, 5.0], [0.0, 0.0]).estimate is None  # nothing to divide by
    with pytest.raises(EvaluationError, match="equal lengths"):
        paired_ratio_interval([1.0], [1.0, 2.0])
