"""`tandem eval switcher|grasp|modes`: Neural Teleop's Tables III, II and I, in simulation."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def _progress(args: argparse.Namespace):
    stream = sys.stderr if args.json else sys.stdout
    return lambda message: print(message, file=stream, flush=True)


def _thresholds(text: str) -> list[float]:
    try:
        values = [float(part) for part in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"comma-separated numbers, not {text!r}") from None
    if not all(0.0 < v < 1.0 for v in values):
        raise argparse.ArgumentTypeError(f"every threshold lies in (0, 1), not {text}")
    return values


def _shipped_features(directory: Path | None):
    """The held-out feature file `tandem eval switcher` reads when no storage is named: the
    checkpoint directory's own ``switcher_heldout.npz``, else the shipped one."""
    from policies.switcher.heldout import HELDOUT_FEATURES_PATH

    if directory is not None and (directory / HELDOUT_FEATURES_PATH.name).is_file():
        return directory / HELDOUT_FEATURES_PATH.name
    return HELDOUT_FEATURES_PATH


def _switcher_held_out(args: argparse.Namespace, metadata: dict, directory: Path | None, progress):
    """(held-out episodes, where they came from) for the checkpoint with `metadata`: the feature
    file given, or the storage given by URL, or (neither given) the shipped feature file when it
    is this checkpoint's, else the server's storage (a switcher trained on one's own
    recordings) or the simulator (one trained on simulated approaches)."""
    from policies.errors import DatasetError
    from policies.switcher.heldout import load_heldout_features
    from policies.switcher.pipeline import held_out_episodes_of

    def from_file(path: Path, features):
        return features.episodes, {
            "kind": "features", "path": str(path), "own": features.belongs_to(metadata),
            "description": features.provenance.get("description", ""),
            "provenance": features.provenance}

    if args.heldout_features:
        path = Path(args.heldout_features)
        return from_file(path, load_heldout_features(path))
    trained_on_storage = (metadata.get("trained_on") or {}).get("source") == "storage"
    missing = None
    if trained_on_storage and not (args.database_url or args.object_store_url):
        path = _shipped_features(directory)
        if path.is_file():
            features = load_heldout_features(path)  # a corrupt file is an error, not skipped
            if features.belongs_to(metadata):
                return from_file(path, features)
        else:
            missing = path
    database = store = None
    if trained_on_storage:
        # Trained on recordings: its held-out episodes are read back from the storage that
        # holds them (the server's, or the collection run's given by URL).
        from server.policies.storage_access import open_server_storage

        database, store = open_server_storage(args.database_url, args.object_store_url)
    try:
        episodes = held_out_episodes_of(metadata, database, store, progress)
    except DatasetError as exc:
        if missing is None:
            raise
        raise DatasetError(f"the held-out features {missing} are missing (`tandem collect "
                           f"switcher-heldout` writes them), and {exc}") from exc
    finally:
        if database is not None:
            database.close()
    source = {"kind": "storage", "database": database.url} if database is not None else \
        {"kind": "simulated"}
    return episodes, source


def _switcher(args: argparse.Namespace) -> int:
    from policies.errors import PolicyError
    from policies.runtime import limit_torch_threads
    from policies.switcher.checkpoint import load_switcher
    from policies.switcher.evaluation import SEED_TABLE_III, paired_difference, threshold_sweep
    from policies.switcher.features import VARIANTS
    from policies.switcher.pipeline import checkpoint_path, evaluate_checkpoints
    from storage.errors import StorageError

    limit_torch_threads(1)
    progress = _progress(args)
    started = time.perf_counter()
    if args.heldout_features and (args.database_url or args.object_store_url):
        print("tandem eval switcher: --heldout-features or --database-url/--object-store-url, "
              "not both", file=sys.stderr)
        return 2
    directory = Path(args.checkpoint_dir) if args.checkpoint_dir else None
    try:
        kwargs = {"directory": directory} if directory else {}
        default_model, default = load_switcher(checkpoint_path("default", **kwargs))
        held_out, source = _switcher_held_out(args, default.metadata, directory, progress)
        rows = evaluate_checkpoints(held_out, VARIANTS, **kwargs)
        sweep = []
        if args.thresholds:
            sweep = [r.as_dict() for r in threshold_sweep(default_model, held_out, args.thresholds)]
    except (PolicyError, StorageError) as exc:
        print(f"tandem eval switcher: {exc}", file=sys.stderr)
        return 1
    by_variant = {r.variant: r for r in rows}
    paired = [paired_difference(by_variant["default"], r).as_dict()
              for r in rows if r.variant != "default"] if "default" in by_variant else []
    summary = {
        "held_out_episodes": len(held_out),
        "held_out_source": source,
        "frame_seconds": held_out[0].control_dt,
        "seed_table_iii": SEED_TABLE_III,
        "rows": [r.as_dict() for r in rows],
        "paired_vs_default": paired,
        "threshold_sweep": sweep,
        "seconds": round(time.perf_counter() - started, 1),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    if source["kind"] == "features":
        own = "" if source["own"] else " (not this switcher's own held-out set)"
        print(f"held-out episodes: {source['path']}{own}"
              + (f"\n  {source['description']}" if source["description"] else ""))
    print(f"\nTable III (held-out {len(held_out)} episodes, {1 / held_out[0].control_dt:.0f} Hz)")
    print(f"{'setting':<14}{'abs frame err':>14}{'abs time err (s)':>18}"
          f"{'first p>0.9 err':>17}{'fired':>7}{'seed frames':>13}")
    for r in rows:
        thr = "-" if r.threshold_frame_error is None else f"{r.threshold_frame_error:.2f}"
        print(f"{r.variant:<14}{r.abs_frame_error:>14.2f}{r.abs_time_error:>18.3f}{thr:>17}"
              f"{r.threshold_fire_rate:>7.0%}{summary['seed_table_iii'][r.variant]:>13.2f}")
    if paired:
        print("\nper-episode frame error, ablation minus default "
              "(95% bootstrap CI; > 0: default better)")
        for d in paired:
            print(f"{d['variant']:<14}{d['mean']:>+8.2f}  [{d['low']:+.2f}, {d['high']:+.2f}]")
    if sweep:
        print("\ndefault model, first frame with p > threshold (signed < 0: before the press; "
              "early: > 10 frames before)")
        print(f"{'threshold':>10}{'fired':>8}{'abs err':>9}{'signed':>8}{'early':>7}")
        for t in sweep:
            fired = t["abs_frame_error"] is not None
            print(f"{t['threshold']:>10.2f}{t['fire_rate']:>8.0%}"
                  + (f"{t['abs_frame_error']:>9.2f}{t['signed_frame_error']:>+8.2f}"
                     f"{t['early_rate']:>7.0%}" if fired else f"{'-':>9}{'-':>8}{'-':>7}"))
    return 0


def _grasp(args: argparse.Namespace) -> int:
    from policies.errors import PolicyError
    from policies.grasp.pipeline import evaluate_grasp_methods

    progress = _progress(args)
    started = time.perf_counter()
    try:
        results = evaluate_grasp_methods(
            Path(args.checkpoint) if args.checkpoint else None,
            methods=args.methods.split(","), modes=args.modes.split(","),
            trials_per_object=args.trials, seed=args.seed, robot=args.robot, progress=progress,
            retries=args.retries, operator=args.operator,
        )
    except PolicyError as exc:
        print(f"tandem eval grasp: {exc}", file=sys.stderr)
        return 1
    summary = {
        "seed_table_ii": {"cvae": {"autonomous": 0.7667, "shared": 0.90}},
        "results": [r.as_dict() for r in results],
        "seconds": round(time.perf_counter() - started, 1),
    }
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    print(f"\nTable II (held-out objects, simulation; shared: the {args.operator} operator)")
    objects = list(results[0].per_object)
    retry_column = f"{f'<={args.retries} retry':>14}" if args.retries else ""
    print(f"{'method':<11}{'mode':<12}" + "".join(f"{o[:12]:>14}" for o in objects) + f"{'mean':>9}"
          + retry_column)
    for r in results:
        cells = "".join(f"{f'{r.per_object[o][0]}/{r.per_object[o][1]}':>14}" for o in objects)
        # First attempts are Table II's figure; retries are a separate column, never mixed in.
        retried = f"{r.success_rate_with_retry:>14.1%}" if args.retries else ""
        print(f"{r.method:<11}{r.mode:<12}{cells}{r.success_rate:>9.1%}{retried}")
    return 0


def _modes(args: argparse.Namespace) -> int:
    from clients.sim_operator.assisted import AssistHabits
    from clients.sim_operator.errors import SimOperatorError
    from server.evaluation.cells import parse_cells, parse_tasks
    from server.evaluation.errors import EvaluationError
    from server.evaluation.harness import ModesEvalConfig, run_modes_eval
    from server.evaluation.report import modes_report, modes_text

    progress = _progress(args)
    try:
        config = ModesEvalConfig(
            tasks=parse_tasks(args.tasks), cells=parse_cells(args.cells), episodes=args.episodes,
            first_seed=args.seed, concurrency=args.concurrency, block=args.block,
            robot=args.robot, skill=args.skill, object_split=args.object_split,
            habits=AssistHabits(press_at=args.press_at, preshape_on_reach=args.preshape_on_reach,
                                neural_hold_at=args.neural_hold_at, press_lead_s=args.press_lead),
            patience_s=args.patience,
            results_path=Path(args.results), resume=args.resume, server=args.server,
            api_key=args.api_key, data_dir=Path(args.data_dir) if args.data_dir else None,
        )
        run = run_modes_eval(config, progress)
    except (EvaluationError, SimOperatorError) as exc:
        print(f"tandem eval modes: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"tandem eval modes: interrupted; finished episodes are in {args.results} "
              "(--resume continues)", file=sys.stderr)
        return 130
    report = modes_report(config, run)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(modes_text(report))
    return 1 if run.run_errors else 0


def _phases(args: argparse.Namespace) -> int:
    from server.evaluation.cells import TABLE_I_CELLS
    from server.evaluation.errors import EvaluationError
    from server.evaluation.phases import episode_phases, phases_table, summarise_phases
    from server.evaluation.records import RecordFile
    from storage.errors import StorageError

    progress = _progress(args)
    try:
        records, _ = RecordFile(args.results).load()
        if not records:
            raise EvaluationError(f"no episode records in {args.results}")
        progress(f"reading the recordings of {sum(r.success for r in records)} successful "
                 f"episodes under {args.data_dir} ...")
        episodes = episode_phases(records, Path(args.data_dir))
    except (EvaluationError, StorageError, OSError) as exc:
        print(f"tandem eval phases: {exc}", file=sys.stderr)
        return 1
    cells = list(dict.fromkeys([*TABLE_I_CELLS, *(r.cell for r in records)]))
    rows = summarise_phases(episodes, cells)
    if args.json:
        print(json.dumps([{"task": r.task, "cell": r.cell, "successes": r.episodes,
                           "mean_seconds": r.mean_seconds, "total_s": r.total} for r in rows],
                         indent=2))
        return 0
    print(f"\nWhere the successful episodes' time goes (simulated s, mean; {len(episodes)} of "
          f"{sum(r.success for r in records)} successes had a recording)")
    print(phases_table(rows))
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `tandem eval switcher`, `grasp`, `modes`, `phases`, `hand-tactile` and `policy`."""
    ev = subparsers.add_parser(
        "eval", help="reproduce the seed tables: switcher (III), grasp policy (II), modes (I)")
    which = ev.add_subparsers(dest="policy", metavar="POLICY", required=True)

    sw = which.add_parser("switcher", help="Table III: switch-frame error, default vs ablations")
    sw.add_argument("--checkpoint-dir",
                    help="directory of switcher*.pt (default: policies/checkpoints)")
    sw.add_argument("--heldout-features", metavar="PATH",
                    help="evaluate on this held-out feature file (`tandem collect "
                         "switcher-heldout`); default, for a switcher trained on recordings with "
                         "no storage named: the checkpoint directory's switcher_heldout.npz or "
                         "the shipped policies/checkpoints/switcher_heldout.npz, if it is that "
                         "switcher's held-out set")
    sw.add_argument("--database-url", help="for a switcher trained on recordings: evaluate on "
                    "its held-out recordings indexed in this database (default, when its "
                    "held-out feature file is not found: the server's)")
    sw.add_argument("--object-store-url", help="... and the object store holding them")
    sw.add_argument("--thresholds", type=_thresholds, default=None, metavar="T1,T2,...",
                    help="also sweep the deployed rule (first p > T) of the default model over "
                         "these thresholds, e.g. 0.8,0.85,0.9 (sessions: TANDEM_SWITCH_THRESHOLD)")
    sw.add_argument("--json", action="store_true")
    sw.set_defaults(func=_switcher)

    gr = which.add_parser("grasp", help="Table II: grasp success on held-out objects")
    gr.add_argument("--checkpoint",
                    help="grasp checkpoint (default: policies/checkpoints/grasp.pt)")
    gr.add_argument("--methods", default="cvae,heuristic")
    gr.add_argument("--modes", default="autonomous,shared")
    gr.add_argument("--trials", type=int, default=5, help="trials per held-out object")
    gr.add_argument("--seed", type=int, default=0)
    gr.add_argument("--retries", type=int, default=0,
                    help="closed-loop retries after a failed first attempt (counted apart)")
    gr.add_argument("--robot", default="xarm7_ability")
    gr.add_argument("--operator", default="side",
                    help="shared mode's simulated operator: the palm beside the object, facing it "
                         "(side); palm down over its top (above); or the open hand over it with "
                         "the wrist as it rests, where the sessions' operators press (over)")
    gr.add_argument("--json", action="store_true")
    gr.set_defaults(func=_grasp)

    from server.evaluation import DEFAULT_PATIENCE_S

    mo = which.add_parser(
        "modes", help="Table I: success, time to success and episode length per mode",
        description="Simulated operators play the same seeded episodes in every cell (teleop, "
                    "assist-manual and assist-neural with a VR hand, assist-neural with a "
                    "controller) through a real server; per-episode results go to a JSONL file "
                    "as they finish.")
    mo.add_argument("--tasks", default="pick_place",
                    help="comma-separated: pick_place,stack,insertion or all")
    mo.add_argument("--cells", default="table1",
                    help="comma-separated cells, table1 (teleop-vr, assist-manual-vr, "
                         "assist-neural-vr, assist-neural-controller) or all (adds "
                         "teleop-controller, copilot-vr, copilot-controller)")
    mo.add_argument("--episodes", type=int, default=30, help="seeded episodes per cell")
    mo.add_argument("--seed", type=int, default=0, help="first seed (episodes use seed..seed+n-1)")
    mo.add_argument("--concurrency", type=int, default=1, help="sessions at once")
    mo.add_argument("--block", type=int, default=5, help="episodes per session")
    mo.add_argument("--robot", default=None, help="robot (default: the server's, xarm7_ability)")
    mo.add_argument("--skill", default="expert", choices=("expert", "novice"))
    mo.add_argument("--preshape-on-reach", action="store_true",
                    help="tracked hands form the grasp during the reach (assist-manual presses "
                         "once it is formed), as in `tandem collect switcher --preshape-on-reach`")
    mo.add_argument("--press-at", default="object", choices=("object", "hover", "pregrasp"),
                    help="assist-manual: press 'grasp' with the open hand over the object and "
                         "the wrist as it is (object), over the operator's own pre-grasp with "
                         "the wrist turned to its grasp (hover), or after descending beside "
                         "the object (pregrasp, the teleop habit)")
    mo.add_argument("--neural-hold-at", default="object", choices=("object", "pregrasp", "hover"),
                    help="assist-neural: hold the hand for the switcher with the open hand over "
                         "the object, the wrist as it is, where `tandem collect switcher` "
                         "operators press and the shipped switcher learnt to fire (object, the "
                         "default); at the pre-grasp after the teleop-style descent, for a "
                         "switcher trained on simulated descents (`tandem train switcher --data "
                         "sim`) (pregrasp); or at the hover point where an assist-manual operator "
                         "with --press-at hover presses (hover)")
    mo.add_argument("--press-lead", type=float, default=0.0, metavar="S",
                    help="assist-manual: press 'grasp' S seconds before the operator's own "
                         "reach ends (default 0: on seeing the robot arrive)")
    mo.add_argument("--object-split", default="train", choices=("train", "held_out"),
                    help="object split the sessions draw their targets from")
    mo.add_argument("--patience", type=float, default=DEFAULT_PATIENCE_S,
                    help="seconds an operator tries an episode before giving up")
    mo.add_argument("--results", default="modes_eval.jsonl", help="per-episode JSONL file")
    mo.add_argument("--resume", action="store_true", help="continue an interrupted --results file")
    mo.add_argument("--server", default=None,
                    help="use this running server instead of starting one")
    mo.add_argument("--api-key", default=None,
                    help="API key for --server (default: TANDEM_API_KEY)")
    mo.add_argument("--data-dir", default=None, help="data directory of the server started here")
    mo.add_argument("--json", action="store_true", help="print the report as JSON")
    mo.set_defaults(func=_modes)

    ph = which.add_parser(
        "phases", help="where Table I's successful episodes spend their time (approach, policy, "
                       "carry), from a modes run's recordings",
        description="Reads a `tandem eval modes` run's per-episode JSONL and the recordings in "
                    "its --data-dir, and splits each successful episode by who drove each step.")
    ph.add_argument("--results", required=True, help="the modes run's per-episode JSONL file")
    ph.add_argument("--data-dir", required=True, help="the modes run's --data-dir")
    ph.add_argument("--json", action="store_true")
    ph.set_defaults(func=_phases)

    from server.commands.hand import add_tactile_parser

    add_tactile_parser(which, _progress)  # `tandem eval hand-tactile`

    from server.commands.task_policy import add_eval_policy_parser

    add_eval_policy_parser(which, _progress)  # `tandem eval policy`

    from server.commands.eval_autonomy import add_eval_autonomy_parser

    add_eval_autonomy_parser(which, _progress)  # `tandem eval autonomy`

    from server.commands.eval_dagger import add_eval_dagger_parser

    add_eval_dagger_parser(which, _progress)  # `tandem eval dagger`
