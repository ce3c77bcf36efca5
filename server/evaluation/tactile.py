"""The tactile test's table (DexGrasp Copilot's Table II in simulation).

The table of `policies.hand.evaluation`'s results (the conditions over one plan of held-out
objects and seeds): success with 95 % Wilson intervals beside the seed's hardware figures. The
trial itself, the conditions and what "point cloud withheld" means are documented there; the
command is in `server.commands.hand`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

Progress = Callable[[str], None]


def tactile_rows(results: Sequence[Any]) -> list[dict[str, Any]]:
    """Per condition (`ConditionResult`): successes, Wilson interval, the grasp stage."""
    from policies.hand.conditions import SEED_TABLE_II
    from server.evaluation.stats import wilson_interval

    rows = []
    for r in results:
        n = len(r.trials)
        rows.append({
            "condition": r.condition, "policy": r.policy, "trials": n,
            "successes": r.successes, "success_rate": wilson_interval(r.successes, n).as_dict(),
            "grasped": r.grasped, "kept_if_grasped": (r.successes / r.grasped) if r.grasped
            else None, "seed_hardware": SEED_TABLE_II.get(r.condition),
        })
    return rows


def tactile_text(rows: Sequence[dict[str, Any]], plan_note: str) -> str:
    """The table the command prints."""
    lines = [f"\nTactile test (hold 3 s, then 10 s shaken, touch only; {plan_note})",
             f"{'condition':<18}{'success':>9}{'rate [95% CI]':>24}{'held after 3 s':>16}"
             f"{'kept if held':>14}{'seed (hw)':>11}  policy"]
    for row in rows:
        rate = row["success_rate"]
        interval = (f"{rate['estimate']:.0%} [{rate['low']:.0%}, {rate['high']:.0%}]"
                    if rate["estimate"] is not None else "-")
        kept = "-" if row["kept_if_grasped"] is None else f"{row['kept_if_grasped']:.0%}"
        seed = "-" if row["seed_hardware"] is None else f"{row['seed_hardware']:.0%}"
        lines.append(f"{row['condition']:<18}{row['successes']:>4}/{row['trials']:<4}"
                     f"{interval:>24}{row['grasped']:>16}{kept:>14}{seed:>11}  {row['policy']}")
    return "\n".join(lines)
