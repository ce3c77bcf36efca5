"""Where a Table I episode's time goes: the phases of successful episodes, from their recordings.

A `tandem eval modes` run leaves per-episode records (JSONL) and, in its data directory, every
episode's recording. Each recorded step says who drove it, so a successful episode splits into:

- ``approach``: the human's steps before the first policy step (all of teleop's human steps);
- ``policy``: the grasp policy's steps (``policy:grasp``, ``policy:task``);
- ``between``: human steps between two policy runs (a hand-back and a second hand-over);
- ``after``: the human's steps after the last policy step (carry, place, release);
- ``hold``: steps in which nobody drove (no or stale input, a pause).

Seconds are steps over the control rate (simulated time). What shortens an assisted episode is
read off this table: the phase that dominates is the one to work on.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from protocol.vocabulary import POLICY_SOURCES, ControlSource
from server.evaluation.errors import EvaluationError
from server.evaluation.records import EpisodeRecord
from storage.recording import RecordingError, read_meta
from storage.recording.provenance import ControlRun, read_provenance

PHASES: tuple[str, ...] = ("approach", "policy", "between", "after", "hold")


@dataclass(frozen=True)
class EpisodePhases:
    cell: str
    task: str
    seed: int
    seconds: dict[str, float]  # phase -> simulated seconds

    @property
    def total(self) -> float:
        return sum(self.seconds.values())


def split_phases(runs: Sequence[ControlRun], control_hz: float) -> dict[str, float]:
    """Simulated seconds per phase of one episode's control runs (see the module docstring)."""
    policy_at = [i for i, run in enumerate(runs) if run.source in POLICY_SOURCES]
    first, last = (policy_at[0], policy_at[-1]) if policy_at else (len(runs), len(runs))
    seconds = dict.fromkeys(PHASES, 0.0)
    for i, run in enumerate(runs):
        if run.source in POLICY_SOURCES:
            phase = "policy"
        elif run.source == ControlSource.HOLD:
            phase = "hold"
        elif i < first:
            phase = "approach"
        elif i > last:
            phase = "after"
        else:
            phase = "between"
        seconds[phase] += run.steps / control_hz
    return seconds


def _recordings_by_seed(directory: Path) -> dict[int, Path]:
    found: dict[int, Path] = {}
    for path in sorted(directory.glob("*.mcap")):
        try:
            meta = read_meta(path)
        except RecordingError:
            continue
        if meta.seed is not None:
            found[int(meta.seed)] = path  # a replayed seed: the session's last try
    return found


def episode_phases(records: Iterable[EpisodeRecord], data_dir: Path) -> list[EpisodePhases]:
    """The phases of every successful record whose recording is under ``data_dir``."""
    recordings = Path(data_dir) / "recordings"
    if not recordings.is_dir():
        raise EvaluationError(f"no recordings under {data_dir} (the run's --data-dir)")
    by_session: dict[str, dict[int, Path]] = {}
    out: list[EpisodePhases] = []
    for record in records:
        if not record.success or record.session_id is None:
            continue
        if record.session_id not in by_session:
            by_session[record.session_id] = _recordings_by_seed(recordings / record.session_id)
        path = by_session[record.session_id].get(record.seed)
        if path is None:
            continue
        recorded = read_provenance(path)
        hz = read_meta(path).control_hz
        out.append(EpisodePhases(record.cell, record.task, record.seed,
                                 split_phases(recorded.runs, hz)))
    return out


@dataclass(frozen=True)
class CellPhases:
    task: str
    cell: str
    episodes: int
    mean_seconds: dict[str, float]

    @property
    def total(self) -> float:
        return sum(self.mean_seconds.values())


def summarise_phases(episodes: Sequence[EpisodePhases], cell_order: Sequence[str]
                     ) -> list[CellPhases]:
    """Mean seconds per phase over each (task, cell)'s successful episodes."""
    groups: dict[tuple[str, str], list[EpisodePhases]] = defaultdict(list)
    for episode in episodes:
        groups[(episode.task, episode.cell)].append(episode)
    order = {cell: i for i, cell in enumerate(cell_order)}
    rows = []
    for (task, cell), members in sorted(groups.items(),
                                        key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))):
        means = {phase: sum(e.seconds[phase] for e in members) / len(members)
                 for phase in PHASES}
        rows.append(CellPhases(task, cell, len(members), means))
    return rows


def phases_table(rows: Sequence[CellPhases]) -> str:
    """The summary as a Markdown table (what docs/benchmarks.md shows)."""
    lines = ["| task | cell | successes | " + " | ".join(f"{p} s" for p in PHASES)
             + " | total s |", "|---|---|---:|" + "---:|" * (len(PHASES) + 1)]
    for r in rows:
        values = " | ".join(f"{r.mean_seconds[p]:.2f}" for p in PHASES)
        lines.append(f"| {r.task} | {r.cell} | {r.episodes} | {values} | {r.total:.2f} |")
    return "\n".join(lines)


__all__ = ["PHASES", "CellPhases", "EpisodePhases", "episode_phases", "phases_table",
           "split_phases", "summarise_phases"]
