"""Interval estimates for the Table I comparison: success rates, mean times, time ratios.

- success rate: the Wilson score interval (well-behaved at 0 %, 100 % and small n, unlike the
  normal approximation);
- mean time to success: Student's t interval over the successful episodes;
- ratio of mean times (a cell against teleop): a percentile bootstrap, resampling each cell's
  successful episodes independently (the cells' successes are different seeds, so they cannot
  be paired), with a fixed generator so a report reproduces;
- ratio of sums over pairs (the same seeds in two cells; an episode's time and its success): a
  percentile bootstrap resampling the pairs together.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as scipy_stats

from server.evaluation.errors import EvaluationError

Z_95 = 1.959963984540054
BOOTSTRAP_RESAMPLES = 4000


@dataclass(frozen=True)
class Interval:
    estimate: float | None
    low: float | None
    high: float | None

    def as_dict(self) -> dict[str, float | None]:
        return {"estimate": self.estimate, "low": self.low, "high": self.high}


EMPTY = Interval(None, None, None)


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> Interval:
    """Wilson score interval of a binomial proportion."""
    if trials < 0 or not 0 <= successes <= max(trials, 0):
        raise EvaluationError(f"need 0 <= successes <= trials, got {successes}/{trials}")
    if trials == 0:
        return EMPTY
    p = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denominator
    return Interval(p, max(0.0, centre - half), min(1.0, centre + half))


def mean_interval(values: Sequence[float], confidence: float = 0.95) -> Interval:
    """Mean with a Student's t interval (no interval from a single value)."""
    data = np.asarray(values, dtype=np.float64)
    if data.size == 0:
        return EMPTY
    mean = float(data.mean())
    if data.size == 1:
        return Interval(mean, None, None)
    sem = float(data.std(ddof=1)) / math.sqrt(data.size)
    t = float(scipy_stats.t.ppf(0.5 + confidence / 2, data.size - 1))
    return Interval(mean, mean - t * sem, mean + t * sem)


def ratio_interval(numerator: Sequence[float], denominator: Sequence[float], *,
                   confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                   seed: int = 0) -> Interval:
    """mean(numerator) / mean(denominator) with a percentile-bootstrap interval."""
    top = np.asarray(numerator, dtype=np.float64)
    bottom = np.asarray(denominator, dtype=np.float64)
    if top.size == 0 or bottom.size == 0 or bottom.mean() <= 0:
        return EMPTY
    estimate = float(top.mean() / bottom.mean())
    if top.size < 2 or bottom.size < 2:
        return Interval(estimate, None, None)
    rng = np.random.default_rng(seed)
    tops = top[rng.integers(top.size, size=(resamples, top.size))].mean(axis=1)
    bottoms = bottom[rng.integers(bottom.size, size=(resamples, bottom.size))].mean(axis=1)
    ratios = tops / bottoms
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(ratios, [alpha, 1.0 - alpha])
    return Interval(estimate, float(low), float(high))


def paired_ratio_interval(numerator: Sequence[float], denominator: Sequence[float], *,
                          confidence: float = 0.95, resamples: int = BOOTSTRAP_RESAMPLES,
                          seed: int = 0) -> Interval:
    """sum(numerator) / sum(denominator) over pairs (numerator[i], denominator[i]), with a
    percentile bootstrap that resamples the pairs together; resamples whose denominator sums to
    zero (no success drawn, say) are left out of the interval."""
    top = np.asarray(numerator, dtype=np.float64)
    bottom = np.asarray(denominator, dtype=np.float64)
    if top.shape != bottom.shape:
        raise EvaluationError(f"pairs need equal lengths, got {top.size} and {bottom.size}")
    if top.size == 0 or bottom.sum() <= 0:
        return EMPTY
    estimate = float(top.sum() / bottom.sum())
    if top.size < 2:
        return Interval(estimate, None, None)
    rng = np.random.default_rng(seed)
    picks = rng.integers(top.size, size=(resamples, top.size))
    sums = bottom[picks].sum(axis=1)
    keep = sums > 0
    ratios = top[picks].sum(axis=1)[keep] / sums[keep]
    alpha = (1.0 - confidence) / 2
    low, high = np.quantile(ratios, [alpha, 1.0 - alpha])
    return Interval(estimate, float(low), float(high))
