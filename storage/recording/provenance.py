"""Who drove which steps, read back from a recording: the runs the index's segments mirror.

A recording's steps each carry their control source and trigger. Consecutive steps with the
same pair form one *run*; the database index summarises an episode as exactly these runs
(``storage.db`` control segments), so after a crash the index is rebuilt from this and nothing
else. Only the small step messages are decoded: point clouds and env states are skipped.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from storage.recording.reader import iter_step_provenance, read_recording_info


@dataclass(frozen=True)
class ControlRun:
    """Steps ``[start_step, end_step)`` under one control source and trigger.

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

    @property
    def steps(self) -> int:
        return self.end_step - self.start_step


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


def control_runs(steps: list[tuple[int, float, int, str, str]], period_s: float
                 ) -> list[ControlRun]:
    """Group ``(step, sim_time, wall_ns, source, trigger)`` rows, in order, into runs."""
    runs: list[ControlRun] = []
    first = 0
    for i in range(1, len(steps) + 1):
        if i < len(steps) and steps[i][3:] == steps[first][3:]:
            continue
        last = steps[i - 1]
        if i < len(steps):  # the run ends where the next one starts
            end_sim, end_wall = steps[i][1], steps[i][2]
        else:
            end_sim, end_wall = last[1] + period_s, last[2] + int(period_s * 1e9)
        start = steps[first]
        runs.append(ControlRun(source=start[3], trigger=start[4], start_step=start[0],
                               end_step=last[0] + 1, start_sim_time=start[1],
                               end_sim_time=end_sim, start_wall_ns=start[2],
                               end_wall_ns=end_wall))
        first = i
    return runs


def _duration(steps: list[tuple[int, float, int, str, str]], period_s: float) -> float | None:
    if not steps:
        return None
    return steps[-1][1] + period_s - steps[0][1]


__all__ = ["ControlRun", "RecordedProvenance", "control_runs", "read_provenance"]
