"""Who drove which steps, read back from a recording: the runs the index's segments mirror.

A recording's steps each carry their control source, trigger, and the sources of the arm's and
the hand's commands. Consecutive steps that agree on all four form one *run*: a run ends
wherever any of them changes (the copilot's hand policy taking the hand while the human keeps
the arm is a new run, though the overall source stays ``human``). The database index
summarises an episode as exactly these runs (``storage.db`` control segments), so after a crash
the index is rebuilt from this and nothing else. Only the small step messages are decoded:
point clouds and env states are skipped.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from protocol.vocabulary import BodyPart
from storage.recording.reader import StepProvenance, iter_step_provenance, read_recording_info

#: A step's provenance as `control_runs` takes it: a `StepProvenance`, or its first five fields
#: (``step, sim_time, wall_ns, source, trigger``), whose parts are then the overall source.
ProvenanceRow = StepProvenance | tuple[int, float, int, str, str]


@dataclass(frozen=True)
class ControlRun:
    """Steps ``[start_step, end_step)`` under one control source, trigger, arm source and hand
    source.

    ``end_step`` is one past the run's last recorded step; the next run starts there unless the
    recorder dropped steps in between (it says so in its events). Times are those of the run's
    first step and of the step after its last (the last run ends at its last step's time plus
    one control period).
    """

    source: str
    trigger: str
    start_step: int
    end_step: int
    start_sim_time: float
    end_sim_time: float
    start_wall_ns: int
    end_wall_ns: int
    arm_source: str
    hand_source: str
    policy_version: str | None = None
    """The policy version label its first step recorded (an episode runs one version)."""

    @property
    def steps(self) -> int:
        return self.end_step - self.start_step

    def part_source(self, part: BodyPart) -> str:
        return self.arm_source if part is BodyPart.ARM else self.hand_source


@dataclass(frozen=True)
class RecordedProvenance:
    """What a finished recording says about its episode, in the index's terms."""

    path: Path
    steps: int  # step messages in the file
    runs: list[ControlRun]
    outcome: str | None  # None: the file has no outcome record
    failure_reason: str | None
    sim_duration_s: float | None  # sim time from the first step to the end of the last
    recovered: bool = False  # rebuilt by recovery from a file a crash left unfinished

    def steps_by_source(self) -> dict[str, int]:
        totals: dict[str, int] = {}
        for run in self.runs:
            totals[run.source] = totals.get(run.source, 0) + run.steps
        return totals

    def steps_by_part(self) -> dict[str, dict[str, int]]:
        """Steps each source drove, per body part: ``{"arm": {"human": n}, "hand": {...}}``."""
        return steps_by_part(self.runs)


def steps_by_part(runs: Sequence[ControlRun]) -> dict[str, dict[str, int]]:
    """Steps per body part and source over ``runs`` (every part is listed, even with none)."""
    totals: dict[str, dict[str, int]] = {part.value: {} for part in BodyPart}
    for run in runs:
        for part in BodyPart:
            counts = totals[part.value]
            source = run.part_source(part)
            counts[source] = counts.get(source, 0) + run.steps
    return totals


def read_provenance(path: str | os.PathLike[str]) -> RecordedProvenance:
    """The control runs, step count and outcome of a finished (or recovered) recording."""
    path = Path(path)
    info = read_recording_info(path)
    period_s = 1.0 / info.meta.control_hz
    steps = list(iter_step_provenance(path))
    return RecordedProvenance(path=path, steps=len(steps), runs=control_runs(steps, period_s),
                              outcome=info.outcome, failure_reason=info.failure_reason,
                              sim_duration_s=_duration(steps, period_s),
                              recovered=info.recovery is not None)


def control_runs(rows: Sequence[ProvenanceRow], period_s: float) -> list[ControlRun]:
    """Group the steps' provenance rows, in order, into runs: a run ends wherever the source,
    the trigger, the arm's source or the hand's source changes."""
    steps = [_full(row) for row in rows]
    runs: list[ControlRun] = []
    first = 0
    for i in range(1, len(steps) + 1):
        if i < len(steps) and _run_key(steps[i]) == _run_key(steps[first]):
            continue
        last = steps[i - 1]
        if i < len(steps):  # the run ends where the next one starts
            end_sim, end_wall = steps[i].sim_time, steps[i].wall_time_ns
        else:
            end_sim = last.sim_time + period_s
            end_wall = last.wall_time_ns + int(period_s * 1e9)
        start = steps[first]
        runs.append(ControlRun(source=start.control_source, trigger=start.trigger,
                               start_step=start.episode_step, end_step=last.episode_step + 1,
                               start_sim_time=start.sim_time, end_sim_time=end_sim,
                               start_wall_ns=start.wall_time_ns, end_wall_ns=end_wall,
                               arm_source=start.arm_source, hand_source=start.hand_source,
                               policy_version=start.policy_version))
        first = i
    return runs


def _run_key(step: StepProvenance) -> tuple[str, str, str, str]:
    """What a run shares: a change in any of these starts a new one (the policy version is
    carried, not compared: an episode runs one version)."""
    return step.control_source, step.trigger, step.arm_source, step.hand_source


def _full(row: ProvenanceRow) -> StepProvenance:
    if isinstance(row, StepProvenance):
        return row
    step, sim_time, wall_ns, source, trigger = row
    return StepProvenance(step, sim_time, wall_ns, source, trigger, source, source)


def _duration(steps: Sequence[StepProvenance], period_s: float) -> float | None:
    if not steps:
        return None
    return steps[-1][1] + period_s - steps[0][1]


__all__ = ["ControlRun", "ProvenanceRow", "RecordedProvenance", "control_runs",
           "read_provenance", "steps_by_part"]
