"""The figures of `tandem eval autonomy` from its records, and their text.

Per arm: success with a Wilson 95 % interval and the loop's overruns. Per corrector arm, from
the control changes the server announced in each episode: interventions per episode (take-overs:
changes from ``policy:task`` to a correction), time to the first one (simulated seconds from the
episode's start), the human-step share (steps under ``human:correction``, and under
``hold:correction``, over all steps of the episode), and per trigger (each detector's
``failure:<reason>``, the corrector's own ``takeover:button``) its precision: of the episodes
whose FIRST take-over it made, the share whose seed the off arm (the same seed, nobody taking
over) failed. Only a first take-over has that counterfactual: after a correction the state is
the human's, not the policy's.
"""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.evaluation.autonomy import OFF, arm_cell, takeover_changes
from server.evaluation.records import EpisodeRecord
from server.evaluation.stats import Interval, mean_interval, wilson_interval

HUMAN = "human:correction"
HELD = "hold:correction"


def steps_by_source(record: EpisodeRecord) -> dict[str, int]:
    """Steps per control source, from the episode's control changes (each applies from its
    step) and its step count."""
    total = record.steps or 0
    changes = sorted((c for c in record.autonomy.get("controls", [])
                      if isinstance(c.get("step"), int)), key=lambda c: c["step"])
    counts: Counter[str] = Counter()
    for change, following in zip(changes, [*changes[1:], None], strict=True):
        end = total if following is None else following["step"]
        state = change.get("state") or change.get("source", "")
        counts[state] += max(0, min(end, total) - change["step"])
    return dict(counts)


@dataclass(frozen=True)
class TriggerRow:
    trigger: str
    takeovers: int
    """Every take-over with this trigger, in all episodes."""
    first: int
    """Episodes whose first take-over it was (with an off run of the seed)."""
    off_failed: int
    """... of which the off run failed."""

    @property
    def precision(self) -> Interval:
        return wilson_interval(self.off_failed, self.first)


@dataclass(frozen=True)
class ArmSummary:
    arm: str
    episodes: int
    successes: int
    overruns: int
    overrun_episodes: int
    interventions: Interval
    episodes_with_intervention: int
    first_intervention_s: Interval
    first_intervention_median_s: float | None
    human_share: float | None
    hold_share: float | None
    triggers: list[TriggerRow]
    own_reasons: dict[str, int]

    @property
    def success(self) -> Interval:
        return wilson_interval(self.successes, self.episodes)

    def as_dict(self) -> dict[str, Any]:
        return {"arm": self.arm, "episodes": self.episodes, "successes": self.successes,
                "success": self.success.as_dict(), "loop_overruns": self.overruns,
                "episodes_with_overruns": self.overrun_episodes,
                "interventions_per_episode": self.interventions.as_dict(),
                "episodes_with_intervention": self.episodes_with_intervention,
                "first_intervention_sim_s": self.first_intervention_s.as_dict(),
                "first_intervention_median_sim_s": self.first_intervention_median_s,
                "human_step_share": self.human_share, "hold_step_share": self.hold_share,
                "own_takeover_reasons": self.own_reasons,
                "triggers": [{"trigger": t.trigger, "takeovers": t.takeovers,
                              "first_takeovers": t.first, "off_failed": t.off_failed,
                              "precision": t.precision.as_dict()} for t in self.triggers]}


def summarise_autonomy(records: Sequence[EpisodeRecord], arms: Sequence[str], device: str
                       ) -> list[ArmSummary]:
    off_cell = arm_cell(OFF, device).name
    off_success = {r.seed: r.success for r in records if r.cell == off_cell}
    return [_arm(arm, [r for r in records if r.cell == arm_cell(arm, device).name],
                 off_success) for arm in arms]


def _arm(arm: str, records: list[EpisodeRecord], off_success: dict[int, bool]) -> ArmSummary:
    counts, firsts = [], []
    human = hold = total = 0
    per_trigger: Counter[str] = Counter()
    first_of: dict[str, list[bool]] = defaultdict(list)
    own: Counter[str] = Counter(reason for r in records
                                for reason in r.autonomy.get("own_takeovers", []))
    for record in records:
        takeovers = takeover_changes(record)
        counts.append(len(takeovers))
        per_trigger.update(str(c["trigger"]) for c in takeovers)
        if takeovers:
            if isinstance(takeovers[0].get("sim_time"), int | float):
                firsts.append(float(takeovers[0]["sim_time"]))
            if record.seed in off_success:
                first_of[str(takeovers[0]["trigger"])].append(not off_success[record.seed])
        by_source = steps_by_source(record)
        human += by_source.get(HUMAN, 0)
        hold += by_source.get(HELD, 0)
        total += record.steps or 0
    triggers = [TriggerRow(t, n, len(first_of[t]), sum(first_of[t]))
                for t, n in sorted(per_trigger.items(), key=lambda kv: -kv[1])]
    overruns = [r.loop_overruns or 0 for r in records]
    return ArmSummary(
        arm=arm, episodes=len(records), successes=sum(r.success for r in records),
        overruns=sum(overruns), overrun_episodes=sum(o > 0 for o in overruns),
        interventions=_non_negative(mean_interval(counts)),
        episodes_with_intervention=sum(c > 0 for c in counts),
        first_intervention_s=_non_negative(mean_interval(firsts)),
        first_intervention_median_s=float(np.median(firsts)) if firsts else None,
        human_share=human / total if total else None, hold_share=hold / total if total else None,
        triggers=triggers, own_reasons=dict(own))


def _non_negative(interval: Interval) -> Interval:
    """A count's or a time's t interval, cut at 0 (it cannot be below)."""
    if interval.low is None or interval.low >= 0:
        return interval
    return Interval(interval.estimate, 0.0, interval.high)


def _pct(interval: Interval) -> str:
    if interval.estimate is None:
        return "-"
    if interval.low is None or interval.high is None:
        return f"{interval.estimate:.0%}"
    return f"{interval.estimate:.0%} [{interval.low:.0%}, {interval.high:.0%}]"


def _num(interval: Interval, unit: str = "") -> str:
    if interval.estimate is None:
        return "-"
    if interval.low is None or interval.high is None:
        return f"{interval.estimate:.2f}{unit}"
    return f"{interval.estimate:.2f}{unit} [{interval.low:.2f}, {interval.high:.2f}]"


def autonomy_text(rows: Sequence[ArmSummary], determinism: Sequence[dict[str, Any]],
                  run_errors: int, seconds: float) -> str:
    """The command's closing summary."""
    lines = ["", f"{'arm':<10}{'episodes':>9}  {'success [Wilson 95 %]':<24}"
                 f"{'interventions/ep':<24}{'first (sim s)':<22}{'human steps':>12}"
                 f"{'overruns':>10}"]
    for row in rows:
        human = "-" if row.human_share is None else f"{row.human_share:.1%}"
        lines.append(f"{row.arm:<10}{row.episodes:>9}  {_pct(row.success):<24}"
                     f"{_num(row.interventions):<24}{_num(row.first_intervention_s, ' s'):<22}"
                     f"{human:>12}{row.overruns:>10}")
    for row in rows:
        if not row.triggers:
            continue
        lines.append(f"\n{row.arm}: take-overs by trigger (precision: the first take-over's "
                     "seed failed with interventions off)")
        for t in row.triggers:
            lines.append(f"  {t.trigger:<28}{t.takeovers:>4} take-overs, first in {t.first:>3} "
                         f"episodes, off run failed in {t.off_failed:>3}: precision "
                         f"{_pct(t.precision)}")
        if row.own_reasons:
            lines.append("  the corrector's own reasons: " + ", ".join(
                f"{k} {v}" for k, v in sorted(row.own_reasons.items())))
    if determinism:
        same = sum(d["same"] for d in determinism)
        worst = max(d["max_abs_diff"] for d in determinism)
        lines.append(f"\ndeterminism up to the first take-over: {same}/{len(determinism)} "
                     f"corrected episodes applied the same actions as the off run of their seed "
                     f"(largest difference {worst:.2g} rad)")
    lines.append(f"\n{run_errors} run errors; {seconds:.0f} s")
    return "\n".join(lines)
