"""Table I from episode records: per task and cell, success, time to success, episode length.

Time to success is the operator's wall-clock time from the episode's start to the server's
success verdict, over successful episodes (what a person spends); the simulated time is given
beside it — the two agree when the control loop kept real time, which the overrun count says.
The ratio is a cell's mean time to success over the baseline's (teleop) on the same task;
Neural Teleop's target for the assisted modes is a ratio <= 0.6 (a >= 40 % cut) at equal or
better success.

Collection time per success is a lab's cost of one demonstration: all the operator's time in the
cell (failed episodes included, each up to the operator's patience) over the successes; its
inverse, successes per operator-hour, is the collection rate a lab plans with. Both are reported
beside the target, not instead of it.

Trajectories per operator-hour (DexGrasp Copilot's measure: 110 under copilot against 90 under
teleop, +22 %) count the time between episodes too: every episode's wall time plus its reset
(from asking for the episode to its start), over the successes. `per_hour_table` sets each
cell beside the teleop cell of its own device, so a device effect is not read as a mode effect.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from server.evaluation.cells import BASELINE, teleop_cell
from server.evaluation.records import EpisodeRecord
from server.evaluation.stats import (
    Interval,
    mean_interval,
    paired_ratio_interval,
    ratio_interval,
    wilson_interval,
)

TARGET_RATIO = 0.6


@dataclass(frozen=True)
class CellSummary:
    task: str
    cell: str
    mode: str
    device: str
    episodes: int
    successes: int
    success: Interval
    time_to_success_s: Interval
    sim_time_to_success_s: Interval
    episode_steps: Interval
    """Episode length in control steps, over successful episodes (as time to success)."""
    ratio_to_baseline: Interval
    paired_ratio: Interval
    """The same ratio over only the seeds both this cell and the baseline solved (a paired
    comparison: the baseline's successes are often only the easiest scenes)."""
    paired_seeds: int
    collection_s_per_success: Interval
    """Wall time of every episode in the cell over its successes, with a bootstrap over the
    episodes (None without a success)."""
    overruns: int
    episodes_with_overruns: int
    policy_grasps: int
    switcher_handovers: int
    policy_lifts: int
    self_grasps: int
    failure_reasons: dict[str, int]
    target_met: bool | None
    """Assisted cells: ratio <= 0.6 and success rate >= the baseline's (None for the baseline)."""
    operator_s_per_success: Interval = Interval(None, None, None)
    """Wall time plus reset time of every episode over the successes, with a bootstrap (None
    without a success, or when a record lacks its reset time)."""
    hand_grasps: int = 0
    """Copilot: reaches on which the hand policy was seen closing."""
    hand_backs: int = 0
    """Copilot: ``hand_back`` presses after a release gesture that did not open the hand."""

    @property
    def trajectories_per_operator_hour(self) -> Interval:
        """3600 s over the operator time per success, resets included."""
        return _per_hour(self.operator_s_per_success)

    @property
    def successes_per_operator_hour(self) -> Interval:
        """3600 s over the collection time per success (the interval's ends swap)."""
        return _per_hour(self.collection_s_per_success)

    def as_dict(self) -> dict[str, Any]:
        return {
            "task": self.task, "cell": self.cell, "mode": self.mode, "device": self.device,
            "episodes": self.episodes, "successes": self.successes,
            "success_rate": self.success.as_dict(),
            "time_to_success_s": self.time_to_success_s.as_dict(),
            "sim_time_to_success_s": self.sim_time_to_success_s.as_dict(),
            "episode_steps": self.episode_steps.as_dict(),
            "time_ratio_to_teleop": self.ratio_to_baseline.as_dict(),
            "paired_time_ratio_to_teleop": self.paired_ratio.as_dict(),
            "paired_seeds": self.paired_seeds,
            "collection_s_per_success": self.collection_s_per_success.as_dict(),
            "successes_per_operator_hour": self.successes_per_operator_hour.as_dict(),
            "loop_overruns": self.overruns, "episodes_with_overruns": self.episodes_with_overruns,
            "policy_grasps": self.policy_grasps, "switcher_handovers": self.switcher_handovers,
            "policy_lifts": self.policy_lifts, "self_grasps": self.self_grasps,
            "failure_reasons": self.failure_reasons, "target_met": self.target_met,
            "operator_s_per_success": self.operator_s_per_success.as_dict(),
            "trajectories_per_operator_hour": self.trajectories_per_operator_hour.as_dict(),
            "hand_grasps": self.hand_grasps, "hand_backs": self.hand_backs,
        }


def _per_hour(per: Interval) -> Interval:
    """3600 s over a time per success (the interval's ends swap)."""
    if per.estimate is None or per.estimate <= 0:
        return Interval(None, None, None)
    return Interval(3600.0 / per.estimate, 3600.0 / per.high if per.high else None,
                    3600.0 / per.low if per.low else None)


def summarise(records: Sequence[EpisodeRecord], cell_order: Sequence[str],
              task_order: Sequence[str]) -> list[CellSummary]:
    """One summary per (task, cell) that has records, tasks then cells in the given order."""
    rows: list[CellSummary] = []
    for task in task_order:
        baseline = [r for r in records if r.task == task and r.cell == BASELINE]
        baseline_times = {r.seed: r.wall_s for r in baseline if r.success}
        baseline_rate = (sum(r.success for r in baseline) / len(baseline)) if baseline else None
        for cell in cell_order:
            mine = [r for r in records if r.task == task and r.cell == cell]
            if mine:
                rows.append(_cell(task, cell, mine, baseline_times, baseline_rate))
    return rows


def _cell(task: str, cell: str, records: list[EpisodeRecord], baseline_times: dict[int, float],
          baseline_rate: float | None) -> CellSummary:
    wins = [r for r in records if r.success]
    times = [r.wall_s for r in wins]
    both = [r for r in wins if r.seed in baseline_times]
    if cell == BASELINE:
        ratio = paired = Interval(1.0, None, None)
    else:
        ratio = ratio_interval(times, list(baseline_times.values()))
        paired = paired_ratio_interval([r.wall_s for r in both],
                                       [baseline_times[r.seed] for r in both])
    rate = len(wins) / len(records)
    target: bool | None = None
    if cell != BASELINE and ratio.estimate is not None and baseline_rate is not None:
        target = ratio.estimate <= TARGET_RATIO and rate >= baseline_rate
    reasons: dict[str, int] = {}
    for r in records:
        if not r.success:
            key = f"{r.outcome}:{r.reason}"
            reasons[key] = reasons.get(key, 0) + 1
    overruns = [r.loop_overruns or 0 for r in records]
    return CellSummary(
        task=task, cell=cell, mode=records[0].mode, device=records[0].device,
        episodes=len(records), successes=len(wins),
        success=wilson_interval(len(wins), len(records)),
        time_to_success_s=mean_interval(times),
        sim_time_to_success_s=mean_interval(
            [r.sim_time_s for r in wins if r.sim_time_s is not None]),
        episode_steps=mean_interval([float(r.steps) for r in wins if r.steps is not None]),
        ratio_to_baseline=ratio, paired_ratio=paired, paired_seeds=len(both),
        collection_s_per_success=paired_ratio_interval([r.wall_s for r in records],
                                                       [float(r.success) for r in records]),
        overruns=sum(overruns), episodes_with_overruns=sum(1 for o in overruns if o > 0),
        policy_grasps=sum(int(r.assist.get("policy_grasps", 0)) for r in records),
        switcher_handovers=sum(int(r.assist.get("switcher_handovers", 0)) for r in records),
        policy_lifts=sum(int(r.assist.get("policy_lifts", 0)) for r in records),
        self_grasps=sum(int(r.assist.get("self_grasps", 0)) for r in records),
        failure_reasons=reasons, target_met=target,
        operator_s_per_success=_operator_s_per_success(records),
        hand_grasps=sum(int(r.assist.get("hand_grasps", 0)) for r in records),
        hand_backs=sum(int(r.assist.get("hand_backs", 0)) for r in records),
    )


def _operator_s_per_success(records: list[EpisodeRecord]) -> Interval:
    if any(r.reset_s is None for r in records):
        return Interval(None, None, None)
    return paired_ratio_interval([r.wall_s + (r.reset_s or 0.0) for r in records],
                                 [float(r.success) for r in records])


def _fmt(interval: Interval, digits: int = 1, percent: bool = False) -> str:
    if interval.estimate is None:
        return "-"
    scale = 100.0 if percent else 1.0
    unit = "%" if percent else ""
    text = f"{interval.estimate * scale:.{digits}f}{unit}"
    if interval.low is not None and interval.high is not None:
        text += f" [{interval.low * scale:.{digits}f}, {interval.high * scale:.{digits}f}]"
    return text


def table(rows: Sequence[CellSummary]) -> str:
    """The summary as a Markdown table (what `docs/benchmarks.md` shows)."""
    lines = [
        ("| task | cell | n | success [95% CI] | time to success s [95% CI] | sim s | "
         "steps [95% CI] | time vs teleop [95% CI] | same seeds: ratio (n) | "
         "collection s / success [95% CI] | successes / operator-hour | "
         "policy grasps / lifts / switcher | self grasps | overruns (episodes) |"),
        "|---|---|---:|---|---|---:|---|---|---|---|---|---|---:|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.task} | {r.cell} | {r.episodes} | {r.successes}/{r.episodes} = "
            f"{_fmt(r.success, 0, percent=True)} | {_fmt(r.time_to_success_s)} | "
            f"{_fmt(Interval(r.sim_time_to_success_s.estimate, None, None))} | "
            f"{_fmt(r.episode_steps, 0)} | {_fmt(r.ratio_to_baseline, 2)} | "
            f"{_fmt(r.paired_ratio, 2)} ({r.paired_seeds}) | "
            f"{_fmt(r.collection_s_per_success, 0)} | {_fmt(r.successes_per_operator_hour, 0)} | "
            f"{r.policy_grasps} / {r.policy_lifts} / {r.switcher_handovers} | {r.self_grasps} | "
            f"{r.overruns} ({r.episodes_with_overruns}) |")
    return "\n".join(lines)


def per_hour_table(rows: Sequence[CellSummary]) -> str:
    """Trajectories per operator-hour (resets included), each cell beside the teleop cell of its
    device on the same task: DexGrasp Copilot's comparison (Markdown)."""
    per_hour = {(r.task, r.cell): r.trajectories_per_operator_hour.estimate for r in rows}
    lines = [
        ("| task | cell | success | time to success s [95% CI] | operator s / success, "
         "resets included [95% CI] | trajectories / operator-hour [95% CI] | vs teleop, "
         "same device | hand grasps / hand_back |"),
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        mine, teleop = per_hour[(r.task, r.cell)], per_hour.get((r.task, teleop_cell(r.device)))
        versus = f"{mine / teleop:.2f}" if mine is not None and teleop else "-"
        lines.append(
            f"| {r.task} | {r.cell} | {r.successes}/{r.episodes} | {_fmt(r.time_to_success_s)} | "
            f"{_fmt(r.operator_s_per_success, 0)} | "
            f"{_fmt(r.trajectories_per_operator_hour, 0)} | {versus} | "
            f"{r.hand_grasps} / {r.hand_backs} |")
    return "\n".join(lines)
