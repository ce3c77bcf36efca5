"""`tandem eval dagger`: rounds of autonomy with the simulated corrector, retraining through the
real scheduler after each, from the current (shipped) policy (`server.evaluation.dagger`)."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from clients.sim_operator.corrector import CORRECTING

if TYPE_CHECKING:
    from server.evaluation.dagger import RoundResult

Progress = Callable[[str], None]


def add_eval_dagger_parser(which: argparse._SubParsersAction,
                           progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem eval dagger` under `which` (the `tandem eval` subcommands)."""
    from policies.task.constants import REPORT_SEEDS
    from policies.task.weighting import WEIGHTINGS
    from server.commands.task_policy import _seeds

    report = f"{REPORT_SEEDS[0]}-{REPORT_SEEDS[0] + 49}"
    ev = which.add_parser(
        "dagger", help="the DAgger loop: collect corrections with the simulated corrector, "
                       "retrain through the scheduler, gate, promote; autonomous success per "
                       "round (Wilson 95 %%), human share, interventions, operator time",
        description="Starts a tandem serve with its scheduler in --out/server, then per round: "
                    "autonomy sessions with the corrector on that round's collection seeds, "
                    "the dataset version frozen, a comparison arm (another weighting, uniform "
                    "by default) retrained beside it, "
                    "the retraining job requested over REST (freeze, retrain, gate, promote), "
                    "and every policy evaluated with interventions off on the report seeds.")
    ev.add_argument("--task", default="pick_place")
    ev.add_argument("--rounds", type=int, default=3)
    ev.add_argument("--episodes", type=int, default=20, help="collected episodes per round")
    ev.add_argument("--first-seed", type=int, default=24000,
                    help="round r collects on seeds first + (r-1) * episodes onwards")
    ev.add_argument("--seeds", type=_seeds, default=_seeds(report),
                    help=f"report seeds, interventions off (default {report})")
    ev.add_argument("--gate-seeds", type=_seeds, default=None,
                    help="the gate's seeds (default: the server's)")
    ev.add_argument("--corrector", default="expert", choices=CORRECTING,
                    help="the simulated corrector's preset (-teleop: every correction's grasp "
                         "teleoperated, never handed to the grasp policy)")
    ev.add_argument("--weighting", default="iwr", choices=WEIGHTINGS,
                    help="the retraining job's weighting: what the gate may promote")
    ev.add_argument("--compare", default=None, choices=WEIGHTINGS,
                    help="the comparison arm's weighting, retrained on the same dataset "
                         "version each round, never promoted (default uniform; iwr when "
                         "--weighting is uniform)")
    ev.add_argument("--no-compare", action="store_true", help="no comparison arm")
    ev.add_argument("--retrain-arg", action="append", default=[], metavar="ARG",
                    help="one more `tandem retrain` argument each round (repeat; e.g. "
                         "--retrain-arg=--epochs --retrain-arg=20)")
    ev.add_argument("--max-steps", type=int, default=600, help="steps per evaluation episode")
    ev.add_argument("--no-grasp-handoff", action="store_true",
                    help="the task policy grasps itself in the sessions, the gate and the "
                         "scores (default: it hands its grasps to the grasp policy, as "
                         "sessions do)")
    ev.add_argument("--concurrency", type=int, default=1, help="collection sessions at once")
    ev.add_argument("--block", type=int, default=5, help="episodes per collection session")
    ev.add_argument("--initial-data", type=Path, default=None,
                    help="a Tandem data directory with the starting policy's demonstrations "
                         "(copied): each round's dataset aggregates them with the corrections")
    ev.add_argument("--out", type=Path, required=True,
                    help="a new directory: the server's data, records, dagger.json, the plot")
    ev.add_argument("--plot", type=Path, default=None,
                    help="the PNG of success per round (default: --out/dagger.png)")
    ev.add_argument("--json", action="store_true", help="print the rounds as JSON")
    ev.add_argument("--render", action="store_true",
                    help="run nothing: print the table of --out's dagger.json and redraw its "
                         "plot (a finished or interrupted run's figures)")
    ev.set_defaults(func=lambda args: _eval_dagger(args, progress(args)))


def _eval_dagger(args: argparse.Namespace, progress: Progress) -> int:
    from server.evaluation.dagger import DaggerConfig, read_rounds, run_dagger
    from server.evaluation.errors import EvaluationError

    if args.render:
        try:
            rounds = read_rounds(args.out)
        except EvaluationError as exc:
            print(f"tandem eval dagger --render: {exc}")
            return 2
        return _report(args, rounds)
    if args.rounds < 1 or args.episodes < 1:
        print("--rounds and --episodes must be at least 1")
        return 2
    compare = None if args.no_compare else (
        args.compare or ("iwr" if args.weighting == "uniform" else "uniform"))
    try:  # DaggerConfig refuses a comparison arm with the run's own weighting
        config = DaggerConfig(
            out_dir=args.out, task=args.task, rounds=args.rounds,
            episodes_per_round=args.episodes, first_collect_seed=args.first_seed,
            report_seeds=tuple(args.seeds), corrector=args.corrector, weighting=args.weighting,
            compare=compare, retrain_args=tuple(args.retrain_arg),
            gate_seeds=None if args.gate_seeds is None else tuple(args.gate_seeds),
            concurrency=args.concurrency, block=args.block, max_steps=args.max_steps,
            grasp_handoff=not args.no_grasp_handoff, initial_data=args.initial_data)
    except EvaluationError as exc:
        print(f"tandem eval dagger: {exc} (--compare, or --no-compare)")
        return 2
    try:
        results = run_dagger(config, progress)
    except EvaluationError as exc:
        print(f"tandem eval dagger stopped: {exc} (what was measured is in "
              f"{args.out / 'dagger.json'})")
        return 1
    return _report(args, results)


def _report(args: argparse.Namespace, results: Sequence[RoundResult]) -> int:
    """The rounds' table and plot (and JSON with --json), after a run or for --render."""
    from server.evaluation.by_object import dagger_objects_table
    from server.evaluation.dagger import dagger_table, plot_rounds

    plot = plot_rounds(results, args.plot or args.out / "dagger.png")
    print(dagger_table(results))
    print("\nby object, weakest collection first: each round's collection successes/episodes "
          "(of the corrected episodes), then the policy each round ends with on the report "
          "seeds\n")
    print(dagger_objects_table(args.out, results))
    print(f"rounds: {len(results) - 1}; figures in {args.out / 'dagger.json'}; plot {plot}")
    if args.json:
        print(json.dumps([r.as_dict() for r in results], indent=2))
    return 0
