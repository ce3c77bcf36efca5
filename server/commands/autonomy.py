"""`tandem autonomy threshold`: the autonomy mode's uncertainty threshold from an intervention
budget (ThriftyDAgger), stored with the task checkpoint.

Runs the task policy on its own on held-out seeds (`policies.task.constants.REPORT_SEEDS` by
default, never trained on), takes the ``(1 - budget)`` quantile of its per-step uncertainty
(`server.worker.autonomy.budget`), and writes the checkpoint again with it in its metadata
(``uncertainty_threshold``), which an autonomy session uses when its config names none.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def register(subparsers: Any) -> None:
    """Add ``autonomy``."""
    parser = subparsers.add_parser("autonomy", help="the autonomy mode's settings")
    sub = parser.add_subparsers(dest="autonomy_command", required=True)
    threshold = sub.add_parser(
        "threshold", help="the uncertainty threshold of an intervention budget, stored with "
                          "the task checkpoint")
    threshold.add_argument("--task", default="pick_place")
    threshold.add_argument("--robot", default="xarm7_ability")
    threshold.add_argument("--checkpoint", type=Path,
                           help="the task policy (default: the shipped one of --task)")
    threshold.add_argument("--budget", type=float, default=0.1,
                           help="fraction of held-out steps that would ask for help")
    threshold.add_argument("--seeds", type=int, default=10, help="held-out rollouts")
    threshold.add_argument("--first-seed", type=int, default=None,
                           help="first held-out seed (default: the report seeds')")
    threshold.add_argument("--max-steps", type=int, default=300)
    threshold.add_argument("--out", type=Path,
                           help="where to write it (default: over --checkpoint)")
    threshold.set_defaults(func=_threshold)


def _threshold(args: argparse.Namespace) -> int:
    from policies.task.checkpoint import default_task_path
    from policies.task.constants import REPORT_SEEDS
    from policies.task.policy import TaskPolicy
    from server.worker.autonomy.budget import (
        rollout_uncertainties,
        store_threshold,
        threshold_for_budget,
    )
    from sim.workcell import Workcell

    path = args.checkpoint or default_task_path(args.task)
    first = REPORT_SEEDS[0] if args.first_seed is None else args.first_seed
    seeds = list(range(first, first + args.seeds))
    policy = TaskPolicy.load(path, args.task, args.robot)
    with Workcell(args.task, robot=args.robot, camera=policy.ensemble.spec.uses_points) as cell:
        found = rollout_uncertainties(cell, policy, seeds, args.max_steps)
    value = threshold_for_budget(found, args.budget)
    version = store_threshold(path, args.out or path, value, args.budget, seeds)
    print(json.dumps({"checkpoint": str(args.out or path), "version": version,
                      "uncertainty_threshold": value, "budget": args.budget,
                      "seeds": [seeds[0], seeds[-1]], "steps": len(found)}))
    return 0
