"""`tandem eval autonomy`: the task policy in ``autonomy`` sessions through a real server, with
interventions off and with the simulated corrector (`server.evaluation.autonomy`)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path

Progress = Callable[[str], None]


def add_eval_autonomy_parser(which: argparse._SubParsersAction,
                             progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem eval autonomy` under `which` (the `tandem eval` subcommands)."""
    from policies.task.constants import REPORT_SEEDS, TUNING_SEEDS
    from server.commands.task_policy import _seeds
    from server.evaluation.autonomy import DEFAULT_TIME_LIMIT_S

    report, tuning = (f"{a}-{b}" for a, b in (REPORT_SEEDS, TUNING_SEEDS))
    ev = which.add_parser(
        "autonomy", help="autonomy through a real server: the task policy with interventions "
                         "off (Wilson 95 %%) and with the simulated corrector (interventions, "
                         "time to the first, human-step share, each detector's precision)",
        description="Every seed is played with interventions off (no detector, a watcher who "
                    "never takes over) and with each corrector (detectors on, the simulated "
                    "corrector taking over when handed the robot or on its own judgement); "
                    "per-episode records go to a JSONL file as they finish.")
    ev.add_argument("--task", default="pick_place")
    ev.add_argument("--seeds", type=_seeds, default=_seeds(report),
                    help=f"A-B or a,b,c (default {report}, the report seeds; tune on {tuning})")
    ev.add_argument("--correctors", default="expert",
                    help="comma-separated corrector presets: expert, novice ('' for none)")
    ev.add_argument("--no-off", action="store_true",
                    help="skip the interventions-off arm (then no detector has a precision)")
    ev.add_argument("--uncertainty-threshold", type=float, default=None,
                    help="the corrector arms' uncertainty threshold (`tandem autonomy threshold "
                         "--budget` on tuning seeds); default: the checkpoint's, else 1.0")
    ev.add_argument("--no-grasp-handoff", action="store_true",
                    help="the task policy grasps itself (sessions' default: it hands its "
                         "grasps to the grasp policy)")
    ev.add_argument("--device", default="controller", choices=("controller", "vr"))
    ev.add_argument("--time-limit", type=float, default=DEFAULT_TIME_LIMIT_S,
                    help="simulated seconds per episode (the server started here)")
    ev.add_argument("--concurrency", type=int, default=1, help="sessions at once")
    ev.add_argument("--block", type=int, default=5, help="episodes per session")
    ev.add_argument("--results", default="autonomy_eval.jsonl", help="per-episode JSONL file")
    ev.add_argument("--resume", action="store_true", help="continue an interrupted --results")
    ev.add_argument("--server", default=None, help="use this running server")
    ev.add_argument("--api-key", default=None, help="API key for --server")
    ev.add_argument("--data-dir", default=None,
                    help="data directory of the server started here (kept; default: temporary)")
    ev.add_argument("--json", action="store_true", help="print the summary as JSON")
    ev.set_defaults(func=lambda args: _eval_autonomy(args, progress(args)))


def _eval_autonomy(args: argparse.Namespace, progress: Progress) -> int:
    from clients.sim_operator.errors import SimOperatorError
    from server.evaluation.autonomy import AutonomyEvalConfig, run_autonomy_eval
    from server.evaluation.autonomy_summary import autonomy_text, summarise_autonomy
    from server.evaluation.errors import EvaluationError

    try:
        config = AutonomyEvalConfig(
            seeds=tuple(args.seeds), task=args.task,
            correctors=tuple(c.strip() for c in args.correctors.split(",") if c.strip()),
            off=not args.no_off, uncertainty_threshold=args.uncertainty_threshold,
            grasp_handoff=not args.no_grasp_handoff, device=args.device,
            concurrency=args.concurrency, block=args.block,
            time_limit_s=args.time_limit, results_path=Path(args.results), resume=args.resume,
            server=args.server, api_key=args.api_key,
            data_dir=Path(args.data_dir) if args.data_dir else None)
        run = run_autonomy_eval(config, progress)
    except (EvaluationError, SimOperatorError) as exc:
        print(f"tandem eval autonomy: {exc}", flush=True)
        return 1
    except KeyboardInterrupt:
        print(f"tandem eval autonomy: interrupted; finished episodes are in {args.results} "
              "(--resume continues)")
        return 130
    rows = summarise_autonomy(run.records, config.arms, config.device)
    if args.json:
        print(json.dumps({"arms": [r.as_dict() for r in rows], "determinism": run.determinism,
                          "run_errors": run.run_errors, "seconds": round(run.seconds, 1),
                          "uncertainty_threshold": config.uncertainty_threshold,
                          "time_limit_s": config.time_limit_s}, indent=2))
    else:
        print(autonomy_text(rows, run.determinism, len(run.run_errors), run.seconds))
    return 1 if run.run_errors else 0
