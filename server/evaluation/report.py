"""What `tandem eval modes` prints: the configuration, the object set, the table, the caveats."""

from __future__ import annotations

import dataclasses
import datetime as dt
from typing import Any

from server.evaluation.cells import BASELINE
from server.evaluation.harness import EvalRun, ModesEvalConfig
from server.evaluation.summary import TARGET_RATIO, per_hour_table, summarise, table

SEED_COPILOT = {
    "note": "DexGrasp Copilot: 110 trajectories per operator-hour under copilot against 90 "
            "under teleop (+22 %); here per operator-hour including resets, against the teleop "
            "cell of the same device.",
    "copilot_per_hour": 110, "teleop_per_hour": 90,
}
SEED_TABLE_I = {
    "note": "Neural Teleop Table I reports success, time to success and episode length for "
            "Bunny-VisionPro teleop vs its assisted system; the target here is a >= 40 % cut in "
            "time to success at equal or better success.",
    "target_time_ratio": TARGET_RATIO,
}


def modes_report(config: ModesEvalConfig, run: EvalRun) -> dict[str, Any]:
    cells = [c.name for c in config.cells]
    rows = summarise(run.records, cells, config.tasks)
    overrun_episodes = sum(r.episodes_with_overruns for r in rows)
    return {
        "date": dt.datetime.now(dt.UTC).isoformat(timespec="seconds"),
        "robot": run.robot,
        "tasks": list(config.tasks),
        "cells": cells,
        "baseline": BASELINE,
        "episodes_per_cell": config.episodes,
        "seeds": [config.first_seed, config.first_seed + config.episodes - 1],
        "object_set": config.object_split,
        "object_set_note": "every session draws its targets from this split (object_split at "
                           "session creation)",
        "skill": config.skill,
        "habits": dataclasses.asdict(config.habits),
        "patience_s": config.patience_s,
        "concurrency": config.concurrency,
        "results_file": str(config.results_path),
        "server": run.server,
        "seconds": round(run.seconds, 1),
        "episodes_recorded": len(run.records),
        "run_errors": run.run_errors,
        "episodes_with_overruns": overrun_episodes,
        "seed_table_i": SEED_TABLE_I,
        "rows": [r.as_dict() for r in rows],
        "table_markdown": table(rows),
        "per_hour_markdown": per_hour_table(rows),
        "seed_copilot": SEED_COPILOT,
    }


def modes_text(report: dict[str, Any]) -> str:
    lines = [
        (f"Table I (simulated operators, {report['skill']}) on {report['robot']}, "
        f"{report['episodes_per_cell']} seeds per cell "
        f"({report['seeds'][0]}-{report['seeds'][1]}), "
        f"objects: {report['object_set']} split ({report['object_set_note']})"),
        "",
        report["table_markdown"],
        "",
        f"target: time ratio <= {TARGET_RATIO} at success >= {report['baseline']}'s; per row:",
    ]
    for row in report["rows"]:
        if row["target_met"] is not None:
            met = "met" if row["target_met"] else "not met"
            lines.append(f"  {row['task']} {row['cell']}: {met}")
    if any(row["mode"] == "copilot" for row in report["rows"]):
        lines += ["", "Trajectories per operator-hour, resets included (DexGrasp Copilot: 110 "
                  "copilot vs 90 teleop, +22 %):", "", report["per_hour_markdown"]]
    if report["episodes_with_overruns"]:
        lines.append(f"{report['episodes_with_overruns']} episode(s) had control-loop overruns: "
                     "their times are not real-time measurements")
    if report["run_errors"]:
        lines.append(f"{len(report['run_errors'])} session(s) could not run: "
                     + "; ".join(e["error"] for e in report["run_errors"]))
    lines.append(f"{report['episodes_recorded']} episodes in {report['results_file']}, "
                 f"{report['seconds']:.0f} s")
    return "\n".join(lines)
