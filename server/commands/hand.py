"""`tandem train hand` and `tandem eval hand-tactile`: the copilot's hand policy.

`train.py` and `eval.py` add these parsers to their own subcommands (this module has no
`register` of its own, so the CLI does not list it as a command); the helpers they share with
their other subcommands (progress lines, registration) are handed in, so all behave the same.

`tandem train hand` trains the learned hand policy on the hybrid dataset, as `tandem train
switcher` trains the switcher from storage. Its two halves: force-controller grasps generated
in simulation on train objects (cached under the data directory; ``--sim-trials``), and the
operators' own grasps in the ``--modes`` episodes (default teleop) recorded through the server,
read back from its database and object store (``TANDEM_*`` settings, or ``--database-url`` /
``--object-store-url``). ``--no-operator-data`` trains on the simulated half only. The
checkpoint (default ``policies/checkpoints/hand.pt``) is registered as the next ``hand`` version
unless ``--no-register``. Progress lines go to stdout (stderr with ``--json``), then a summary.

`tandem eval hand-tactile` runs the tactile test (`policies.hand.evaluation`) and prints its
table (`server.evaluation.tactile`).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

from server.commands.training_store import add_training_store_arguments

Progress = Callable[[str], None]
Register = Callable[[argparse.Namespace, str, Path, dict[str, Any], Progress],
                    dict[str, Any] | None]


def add_hand_parser(which: argparse._SubParsersAction, register: Register,
                    progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem train hand` under `which` (the `tandem train` subcommands)."""
    hand = which.add_parser(
        "hand", help="learned hand policy (GRU, behaviour cloning on force-controller grasps "
                     "and operators' grasps from storage)")
    hand.add_argument("--sim-trials", type=int, default=84,
                      help="force-controller trials to generate (train objects; only those that "
                           "keep the object become training grasps)")
    hand.add_argument("--sim-seed", type=int, default=None,
                      help="first seed of the generated trials (default 2000)")
    hand.add_argument("--regenerate", action="store_true",
                      help="ignore cached generated grasps")
    hand.add_argument("--modes", default="teleop",
                      help="comma-separated session modes whose operator grasps to read")
    hand.add_argument("--no-operator-data", action="store_true",
                      help="train on the generated grasps only (storage is not read)")
    hand.add_argument("--epochs", type=int, default=60)
    hand.add_argument("--hidden", type=int, default=64, help="GRU width")
    hand.add_argument("--seed", type=int, default=0)
    hand.add_argument("--robot", default="xarm7_ability")
    hand.add_argument("--task", default="pick_place")
    hand.add_argument("--threads", type=int, default=1, help="torch threads")
    hand.add_argument("--out", help="checkpoint path (default: policies/checkpoints/hand.pt)")
    hand.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_training_store_arguments(hand)
    hand.set_defaults(func=lambda args: _train_hand(args, register, progress(args)))


def _train_hand(args: argparse.Namespace, register: Register, progress: Progress) -> int:
    from policies.errors import PolicyError
    from policies.hand.pipeline import SIM_FIRST_SEED, SimDataSpec, sim_dataset, train_and_save
    from policies.hand.training import HandTrainConfig
    from policies.runtime import limit_torch_threads
    from sim.errors import SimError

    limit_torch_threads(args.threads)
    started = time.perf_counter()
    spec = SimDataSpec(args.sim_trials, SIM_FIRST_SEED if args.sim_seed is None
                       else args.sim_seed, args.task, args.robot)
    try:
        parts = [sim_dataset(spec, use_cache=not args.regenerate, progress=progress)]
        if not args.no_operator_data:
            parts.append(_operator_data(args, progress))
        result = train_and_save(
            parts, HandTrainConfig(epochs=args.epochs, hidden=args.hidden, seed=args.seed,
                                   threads=args.threads),
            Path(args.out) if args.out else None, args.robot, progress)
    except (PolicyError, SimError) as exc:
        print(f"tandem train hand: {exc}", file=sys.stderr)
        return 1
    summary: dict[str, Any] = {
        "data": result.data, "training": asdict(result.report), "path": result.path,
        "version": result.version, "seconds": round(time.perf_counter() - started, 1),
    }
    summary["registered"] = register(args, "hand", Path(result.path), {
        "data": result.data, "held_out_rms_rad": result.report.held_out_rms}, progress)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
        return 0
    report = result.report
    print(f"\nhand policy training: {report.n_train} train / {report.n_held_out} held-out "
          f"grasps, {report.train_steps} train steps, {summary['seconds']} s "
          f"(training {report.seconds:.1f} s)")
    for source, sizes in result.data.items():
        print(f"  {source:<18}{sizes['sequences']:>5} grasps {sizes['steps']:>7} steps")
    rms = ", ".join(f"{k} {v:.4f}" for k, v in report.held_out_rms.items())
    print(f"held-out RMS error of targets - q (rad): {rms or 'no held-out grasps'}")
    print(f"final loss {report.epoch_losses[-1]:.4f} -> {result.path} ({result.version})"
          if report.epoch_losses else f"-> {result.path} ({result.version})")
    if summary["registered"] is not None:
        print(f"registered {summary['registered']['label']}")
    return 0


def _operator_data(args: argparse.Namespace, progress: Progress):  # -> HandDataset
    from policies.hand.pipeline import stored_dataset
    from server.policies.storage_access import open_server_storage

    modes = tuple(m for m in args.modes.split(",") if m)
    database, store = open_server_storage(args.database_url, args.object_store_url)
    try:
        dataset = stored_dataset(database, store, args.robot, args.task, modes, progress)
    finally:
        database.close()
    if not dataset.sequences:
        progress(f"[hand] no {'/'.join(modes)} recordings of {args.robot} in {database.url}: "
                 f"training on generated grasps only (record some with `tandem eval modes "
                 f"--cells teleop-vr --data-dir ...`, or pass --no-operator-data)")
    return dataset


def add_tactile_parser(which: argparse._SubParsersAction,
                       progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem eval hand-tactile` under `which` (the `tandem eval` subcommands)."""
    from policies.hand.conditions import CONDITIONS, DEFAULT_CONDITIONS
    from server.evaluation.operator_grip import OPERATOR
    from sim.scripted.hand_trial import APPROACHES

    ta = which.add_parser(
        "hand-tactile", help="DexGrasp Copilot Table II: grasp, hold 3 s, hold 10 s shaken "
                             "(no force / resultant force / learned hand policy)")
    ta.add_argument("--conditions", default=",".join(DEFAULT_CONDITIONS),
                    help=f"comma-separated, of {', '.join(CONDITIONS)}")
    ta.add_argument("--trials", type=int, default=56,
                    help="trials per condition (objects of the split round-robin)")
    ta.add_argument("--split", default="held_out", choices=("held_out", "train"),
                    help="object split (report on held_out; tune on train)")
    ta.add_argument("--seed", type=int, default=5000,
                    help="first seed (trial i uses seed + i; tuning used 1000-1999, training "
                         "data 2000-4999)")
    ta.add_argument("--checkpoint", help="hand policy (default: policies/checkpoints/hand.pt)")
    ta.add_argument("--c", type=float, default=None, help="force controller c (rad)")
    ta.add_argument("--k", type=float, default=None, help="force controller k (1/N)")
    ta.add_argument("--thumb", type=float, default=None,
                    help="force controller: the thumb's increment as a share of the fingers'")
    ta.add_argument("--approach", default="scripted", choices=(*APPROACHES, OPERATOR),
                    help="where the arm brings the hand: the scripted grasp pose (the test's), "
                         "the top cage grip (jittered), or the simulated operator's own aim")
    ta.add_argument("--robot", default="xarm7_ability")
    ta.add_argument("--json", action="store_true")
    ta.set_defaults(func=lambda args: _hand_tactile(args, progress(args)))


def _hand_tactile(args: argparse.Namespace, progress: Progress) -> int:
    from dataclasses import replace

    from policies.errors import PolicyError
    from policies.hand.evaluation import run_tactile_test, tactile_plan
    from policies.hand.force_controller import CAGE_GRIP
    from policies.hand.pipeline import SIM_CONTROLLERS
    from policies.runtime import limit_torch_threads
    from server.evaluation.operator_grip import OPERATOR, operator_grip
    from server.evaluation.tactile import tactile_rows, tactile_text
    from sim.errors import SimError

    limit_torch_threads(1)
    started = time.perf_counter()
    # The constants for where the hand comes (the operator's grip opens as the cage's).
    controller = SIM_CONTROLLERS.get(args.approach, CAGE_GRIP)
    if args.c is not None:
        controller = replace(controller, c=args.c)
    if args.k is not None:
        controller = replace(controller, k=args.k)
    if args.thumb is not None:
        controller = replace(controller, thumb_scale=args.thumb)
    try:
        plan = tactile_plan(args.split, args.trials, args.seed)
        approach = operator_grip(args.robot) if args.approach == OPERATOR else args.approach
        results = run_tactile_test(plan, [c for c in args.conditions.split(",") if c],
                                   controller, args.checkpoint, args.robot, progress=progress,
                                   approach=approach)
    except (PolicyError, SimError) as exc:
        print(f"tandem eval hand-tactile: {exc}", file=sys.stderr)
        return 1
    rows = tactile_rows(results)
    objects = sorted({o for o, _ in plan})
    note = (f"{args.split} objects x{len(objects)}, seeds {args.seed}-{args.seed + len(plan) - 1}"
            f", {args.approach} approach")
    if args.json:
        print(json.dumps({"plan": {"split": args.split, "objects": objects,
                                   "approach": args.approach,
                                   "seeds": [args.seed, args.seed + len(plan) - 1]},
                          "rows": rows, "trials": [r.as_dict() for r in results],
                          "seconds": round(time.perf_counter() - started, 1)}, indent=2))
        return 0
    print(tactile_text(rows, note))
    print(f"({round(time.perf_counter() - started)} s)")
    return 0
