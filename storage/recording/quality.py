"""Automatic quality flags of a finished recording: what a reviewer should look at first.

Four flags, each over stretches of consecutive steps (thresholds: `QualityThresholds`, set by
the server's settings, ``TANDEM_QUALITY__*``):

- ``motionless``: no arm or hand joint moved more than ``motionless_rad`` per step for at
  least ``motionless_s`` of simulated time (an operator who walked away, a policy stuck);
- ``jerky``: the action jumps, an action component changing by more than ``jerk_rad`` from one
  step to the next (the action-jump statistic: the largest absolute change of any component;
  its 99th percentile and maximum are kept in the statistics whatever the flags);
- ``input_gap``: a person drove (overall source ``human`` or ``human:*``) while no new
  operator sample had arrived for more than ``input_gap_s`` of wall time (a network stall or
  a lost tracker);
- ``loop_overrun``: a step came more than ``overrun_factor`` control periods of wall time after
  the previous one (the control loop fell behind), or recorded steps are missing in between.

Each raised flag says in how many separate stretches, over how many steps, from which step
first, and its worst value (seconds still, the largest jump, the longest gap in seconds, the
longest step interval in seconds).
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from storage.recording.reader import iter_steps, read_meta
from storage.recording.step import StepRecord, is_intervention


@dataclass(frozen=True)
class QualityThresholds:
    motionless_s: float = 3.0
    motionless_rad: float = 1e-3
    jerk_rad: float = 0.35
    input_gap_s: float = 0.5
    overrun_factor: float = 2.0

    def to_dict(self) -> dict[str, float]:
        return asdict(self)


@dataclass(frozen=True)
class QualityFlag:
    flag: str
    occurrences: int
    steps: int
    first_step: int
    worst: float


@dataclass(frozen=True)
class QualityReport:
    flags: list[QualityFlag]
    stats: dict[str, Any] = field(default_factory=dict)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` of each run of True in ``mask``."""
    padded = np.concatenate(([False], mask.astype(bool), [False]))
    edges = np.flatnonzero(np.diff(padded.astype(np.int8)))
    return list(zip(edges[0::2].tolist(), edges[1::2].tolist(), strict=True))


def _flag(name: str, runs: list[tuple[int, int]], steps: np.ndarray, worst: float
          ) -> QualityFlag | None:
    if not runs:
        return None
    return QualityFlag(name, len(runs), int(sum(end - start for start, end in runs)),
                       int(steps[runs[0][0]]), float(worst))


def assess_steps(steps: Iterable[StepRecord], control_hz: float,
                 thresholds: QualityThresholds) -> QualityReport:
    """The flags and statistics of these steps (in order) of an episode at ``control_hz``."""
    records = list(steps)
    count = len(records)
    stats: dict[str, Any] = {"steps": count}
    if count < 2:
        return QualityReport([], stats)
    index = np.array([s.episode_step for s in records], dtype=np.int64)
    sim = np.array([s.sim_time for s in records], dtype=np.float64)
    wall = np.array([s.wall_time_ns for s in records], dtype=np.float64) / 1e9
    qpos = np.stack([np.asarray(s.qpos, dtype=np.float64) for s in records])
    action = np.stack([np.asarray(s.action, dtype=np.float64) for s in records])
    flags: list[QualityFlag | None] = []

    # motionless: a run of still steps lasting motionless_s of simulated time
    moved = np.concatenate(([np.inf], np.abs(np.diff(qpos, axis=0)).max(axis=1)))
    still = [(a, b) for a, b in _runs(moved < thresholds.motionless_rad)
             if sim[b - 1] - sim[max(a - 1, 0)] >= thresholds.motionless_s]
    longest_still = max((sim[b - 1] - sim[max(a - 1, 0)] for a, b in still), default=0.0)
    flags.append(_flag("motionless", still, index, longest_still))
    stats["longest_still_s"] = float(longest_still)

    # jerky: the action-jump statistic
    jump = np.concatenate(([0.0], np.abs(np.diff(action, axis=0)).max(axis=1)))
    stats["action_jump_p99"] = float(np.percentile(jump[1:], 99))
    stats["action_jump_max"] = float(jump.max())
    flags.append(_flag("jerky", _runs(jump > thresholds.jerk_rad), index, jump.max()))

    # input_gap: a person drives on an old sample
    gap = np.zeros(count)
    last_seq, last_change = records[0].operator_seq, wall[0]
    for i, step in enumerate(records):
        if step.operator_seq is not None and step.operator_seq != last_seq:
            last_seq, last_change = step.operator_seq, wall[i]
        if is_intervention(step.control_source):
            gap[i] = wall[i] - last_change
        else:  # no one waits for input while a policy drives
            last_change = wall[i]
    gaps = _runs(gap > thresholds.input_gap_s)
    stats["longest_input_gap_s"] = float(gap.max())
    flags.append(_flag("input_gap", gaps, index, gap.max()))

    # loop_overrun: late steps, or recorded steps missing
    interval = np.concatenate(([0.0], np.diff(wall)))
    late = interval > thresholds.overrun_factor / control_hz
    late |= np.concatenate(([False], np.diff(index) > 1))
    stats["slowest_step_s"] = float(interval.max())
    flags.append(_flag("loop_overrun", _runs(late), index, interval.max()))
    return QualityReport([f for f in flags if f is not None], stats)


def assess_recording(path: str | os.PathLike[str], thresholds: QualityThresholds
                     ) -> QualityReport:
    """`assess_steps` of a finished recording, at the control rate its metadata names."""
    return assess_steps(iter_steps(path), read_meta(path).control_hz, thresholds)
