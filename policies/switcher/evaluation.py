"""Neural Teleop Table III: how far from the operator's switch frame the switcher switches.

The seed's metric takes, per held-out episode, the frame with the highest predicted probability
and reports the mean absolute difference to the ground-truth switch frame, in frames and in
seconds. We also report what the deployed rule (first frame with p > threshold) does, because
that is what a session sees: its error over the episodes where it fired, and how often it never
fired at all. Models evaluated on the same episodes are compared pairwise (`paired_difference`):
the per-episode error difference with a bootstrap interval, since a few hard episodes dominate
a 30-40 episode mean. `threshold_sweep` shows what other thresholds than the seed's 0.9 would
do on the same episodes, for a lab that calibrates the deployed rule on its own recordings.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from policies.errors import DatasetError
from policies.switcher.dataset import SwitcherEpisode
from policies.switcher.detector import DEFAULT_THRESHOLD
from policies.switcher.inference import frame_probabilities
from policies.switcher.labels import INNER_WINDOW
from policies.switcher.model import SwitcherNet

SEED_TABLE_III: dict[str, float] = {
    "default": 5.67, "camera_frame": 7.56, "mean_point": 16.44, "ee_pose": 16.11,
}
"""Neural Teleop's Table III, abs frame error per variant: the baseline `tandem eval switcher`
reports beside ours, and (the default's) the gate a retrained switcher must pass to be
registered."""


@dataclass(frozen=True)
class SwitcherEvaluation:
    """Table III figures for one model over a set of episodes."""

    variant: str
    n_episodes: int
    abs_frame_error: float  # mean |argmax p - switch frame|, frames
    abs_time_error: float  # the same in seconds
    median_frame_error: float
    threshold_frame_error: float | None  # mean |first p > threshold - switch| where it fired
    threshold_fire_rate: float  # fraction of episodes where p ever exceeded the threshold
    threshold: float
    episode_ids: tuple[str, ...] = ()
    frame_errors: tuple[int, ...] = ()  # |argmax p - switch frame| per episode, same order

    def as_dict(self) -> dict:
        """Plain-data form for JSON output."""
        return {**self.__dict__, "episode_ids": list(self.episode_ids),
                "frame_errors": list(self.frame_errors)}


@dataclass(frozen=True)
class PairedDifference:
    """Mean over episodes of (`variant`'s frame error - `baseline`'s), with a 95 % bootstrap
    interval: an interval above 0 means the baseline is better on these episodes."""

    variant: str
    baseline: str
    n_episodes: int
    mean: float
    low: float
    high: float

    def as_dict(self) -> dict:
        """Plain-data form for JSON output."""
        return dict(self.__dict__)


def paired_difference(baseline: SwitcherEvaluation, other: SwitcherEvaluation, *,
                      samples: int = 10_000, seed: int = 0) -> PairedDifference:
    """`other` minus `baseline`, episode by episode (both must cover the same episodes)."""
    if baseline.episode_ids != other.episode_ids or not baseline.episode_ids:
        raise DatasetError("a paired comparison needs both models evaluated on the same episodes")
    diff = np.asarray(other.frame_errors, float) - np.asarray(baseline.frame_errors, float)
    rng = np.random.default_rng(seed)
    means = diff[rng.integers(0, diff.size, (samples, diff.size))].mean(axis=1)
    low, high = np.quantile(means, [0.025, 0.975])
    return PairedDifference(other.variant, baseline.variant, int(diff.size), float(diff.mean()),
                            float(low), float(high))


def evaluate_switcher(
    model: SwitcherNet, episodes: Sequence[SwitcherEpisode], threshold: float = DEFAULT_THRESHOLD
) -> SwitcherEvaluation:
    """Table III metrics of `model` over `episodes` (normally the held-out 20 %)."""
    if not episodes:
        raise DatasetError("no episodes to evaluate the switcher on")
    traces = [(frame_probabilities(model, e.features(model.variant)), e.switch_frame)
              for e in episodes]
    frame_errors = [abs(int(np.argmax(p)) - switch_frame) for p, switch_frame in traces]
    time_errors = [error * e.control_dt for error, e in zip(frame_errors, episodes, strict=True)]
    (deployed,) = sweep_traces(traces, [threshold])  # the rule a session runs
    return SwitcherEvaluation(
        variant=model.variant,
        n_episodes=len(episodes),
        abs_frame_error=float(np.mean(frame_errors)),
        abs_time_error=float(np.mean(time_errors)),
        median_frame_error=float(np.median(frame_errors)),
        threshold_frame_error=deployed.abs_frame_error,
        threshold_fire_rate=deployed.fire_rate,
        threshold=threshold,
        episode_ids=tuple(e.episode_id for e in episodes),
        frame_errors=tuple(int(e) for e in frame_errors),
    )


@dataclass(frozen=True)
class ThresholdRow:
    """What the rule "first frame with p > `threshold`" does over a set of episodes."""

    threshold: float
    fire_rate: float  # share of episodes where it fired at all
    abs_frame_error: float | None  # mean |first p > threshold - switch| where it fired
    signed_frame_error: float | None  # the same signed: < 0 fired before the operator pressed
    early_rate: float | None  # share of those fires more than INNER_WINDOW frames early

    def as_dict(self) -> dict:
        return dict(self.__dict__)


def threshold_sweep(model: SwitcherNet, episodes: Sequence[SwitcherEpisode],
                    thresholds: Sequence[float]) -> list[ThresholdRow]:
    """The deployed rule at each of `thresholds` over `episodes` (each episode's probabilities
    computed once). Firing well before the press is the false positive the seed's high
    threshold guards against: the switcher taking over while the operator only hovers."""
    return sweep_traces([(frame_probabilities(model, e.features(model.variant)), e.switch_frame)
                         for e in episodes], thresholds)


def sweep_traces(traces: Sequence[tuple[np.ndarray, int]],
                 thresholds: Sequence[float]) -> list[ThresholdRow]:
    """`threshold_sweep` over given (per-frame probabilities, switch frame) pairs."""
    bad = [t for t in thresholds if not 0.0 < t < 1.0]
    if bad or not thresholds:
        raise DatasetError(f"thresholds must lie in (0, 1), got {list(thresholds)!r}")
    if not traces:
        raise DatasetError("no episodes to sweep the switch threshold on")
    rows = []
    for threshold in thresholds:
        offsets = []
        for p, switch_frame in traces:
            above = np.flatnonzero(np.asarray(p) > threshold)
            if above.size:
                offsets.append(int(above[0]) - switch_frame)
        fired = np.asarray(offsets, dtype=float)
        rows.append(ThresholdRow(
            threshold=float(threshold),
            fire_rate=len(offsets) / len(traces),
            abs_frame_error=float(np.abs(fired).mean()) if fired.size else None,
            signed_frame_error=float(fired.mean()) if fired.size else None,
            early_rate=float((fired < -INNER_WINDOW).mean()) if fired.size else None,
        ))
    return rows
