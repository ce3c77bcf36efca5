"""`tandem train switcher|grasp`: reproduce the shipped policy checkpoints from data.

Training runs in this process (it is a command, not the server), prints progress lines and ends
with a summary (`--json`: the summary as JSON on stdout, progress on stderr).

The checkpoint it writes is registered as the next policy version (uploaded to the object store,
indexed with its evaluation metrics, parent = the previous latest version) in the server's
database and store (``TANDEM_*`` settings, or ``--database-url`` / ``--object-store-url``), so
the next session runs it; ``--no-register`` only writes the file. For the switcher, the default
model is the version sessions run, registered only if its held-out frame error passes the gate
(``--max-frame-error``, default Neural Teleop's 5.67 frames: a retraining on too few or bad
corrections must not reach sessions); the ablations are evaluation baselines and stay files.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any

from server.commands.training_store import add_training_store_arguments


def _progress(args: argparse.Namespace):
    stream = sys.stderr if args.json else sys.stdout
    return lambda message: print(message, file=stream, flush=True)


def _register(args: argparse.Namespace, kind: str, path: Path, metrics: dict[str, Any],
              progress) -> dict[str, Any] | None:
    """Register the checkpoint at `path` unless ``--no-register``; what was registered."""
    if args.no_register:
        return None
    from server.policies.storage_access import open_server_storage
    from server.policies.versions import register_checkpoint

    database, store = open_server_storage(args.database_url, args.object_store_url)
    try:
        # A person training by hand means "run this": it is promoted (unless the kind is
        # pinned). Scheduled retraining registers without promoting and leaves it to the gate.
        registered = register_checkpoint(database, store, kind, path, metrics, promote=True,
                                         actor="tandem train")
    finally:
        database.close()
    progress(f"[{kind}] registered {registered.label} ({registered.checkpoint_key}, parent "
             f"{registered.parent or 'none: sessions ran the shipped checkpoint'})"
             + ("" if registered.promoted else f"; not promoted: {kind} is pinned"))
    return asdict(registered)


def _frames(text: str) -> float:
    value = float(text)
    if not value >= 0:  # also refuses nan
        raise argparse.ArgumentTypeError(f"a frame error gate is >= 0 frames, not {text}")
    return value


def _count(text: str) -> int:
    from sim.objects.catalog import MAX_SYNTHESIS_OBJECTS

    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, not {text!r}") from None
    if not 0 <= value <= MAX_SYNTHESIS_OBJECTS:
        raise argparse.ArgumentTypeError(f"between 0 and {MAX_SYNTHESIS_OBJECTS}, not {value}")
    return value


def _switcher(args: argparse.Namespace) -> int:
    from policies.errors import PolicyError
    from policies.runtime import limit_torch_threads
    from policies.switcher.features import VARIANTS
    from policies.switcher.pipeline import SimDataSpec, sim_episodes, train_and_evaluate
    from policies.switcher.training import SwitcherTrainConfig

    limit_torch_threads(args.threads)
    progress = _progress(args)
    started = time.perf_counter()
    variants = VARIANTS if args.variant == "all" else (args.variant,)
    try:
        if args.data == "sim":
            spec = SimDataSpec(args.episodes, args.seed, args.task, args.robot, args.workers)
            episodes = sim_episodes(spec, progress, use_cache=not args.regenerate)
            description = {"source": "sim-generator", **asdict(spec)}
        else:
            episodes, description = _stored_episodes(args, progress)
        config = SwitcherTrainConfig(epochs=args.epochs, seed=args.seed, threads=args.threads)
        out_dir = Path(args.out_dir) if args.out_dir else None
        results = train_and_evaluate(
            episodes, variants, config, **({"out_dir": out_dir} if out_dir else {}),
            data_description=description, progress=progress,
        )
    except PolicyError as exc:
        print(f"tandem train switcher: {exc}", file=sys.stderr)
        return 1
    default = next((r for r in results if r.variant == "default"), None)
    registered = refusal = None
    if default is not None and not args.no_register:
        from policies.switcher.evaluation import SEED_TABLE_III
        from server.policies.versions import switcher_gate_refusal

        gate = SEED_TABLE_III["default"] if args.max_frame_error is None else args.max_frame_error
        refusal = switcher_gate_refusal(default.evaluation, gate)
    if refusal is not None:
        print(f"tandem train switcher: not registered: {refusal} (the checkpoints are written; "
              f"sessions keep the version they run; --max-frame-error sets the gate)",
              file=sys.stderr)
    elif default is not None:
        registered = _register(args, "switcher", Path(default.path), {
            "data": description, "episodes": len(episodes),
            "table_iii": {r.variant: r.evaluation for r in results},
        }, progress)
    summary = {
        "episodes": len(episodes),
        "data": description,
        "seconds": round(time.perf_counter() - started, 1),
        "variants": [asdict(r) for r in results],
        "registered": registered,
        "not_registered": refusal,
    }
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(f"\nswitcher training: {len(episodes)} episodes, {summary['seconds']} s")
        print(f"{'variant':<14}{'abs frame err':>14}{'abs time err (s)':>18}  checkpoint")
        for r in results:
            print(f"{r.variant:<14}{r.evaluation['abs_frame_error']:>14.2f}"
                  f"{r.evaluation['abs_time_error']:>18.3f}  {r.path} ({r.version})")
        if registered is not None:
            print(f"registered {registered['label']}")
        elif refusal is not None:
            print(f"not registered: {refusal}")
    return 0 if refusal is None else 1


def _stored_episodes(args: argparse.Namespace, progress):
    """assist-manual episodes recorded through the server, read back from its DB + store."""
    from policies.switcher.recorded import recorded_switcher_episodes
    from server.policies.storage_access import open_server_storage
    from storage.recording.ids import parse_episode_recording_id

    database, store = open_server_storage(args.database_url, args.object_store_url)
    try:
        episodes = recorded_switcher_episodes(database, store, task=args.task, robot=args.robot,
                                              progress=progress)
    finally:
        database.close()
    if len(episodes) < 2:
        from policies.errors import DatasetError

        raise DatasetError(
            f"{len(episodes)} assist-manual recordings with a hand-over in {database.url}: record "
            f"some first (`tandem collect switcher`), point --database-url/--object-store-url at "
            f"the storage that holds them, or train on simulated approaches (--data sim)")
    ids = [e.episode_id for e in episodes]
    return episodes, {"source": "storage", "database": database.url,
                      "object_store": type(store).__name__, "task": args.task,
                      "robot": args.robot, "mode": "assist-manual",
                      "sessions": len({parse_episode_recording_id(i)[0] for i in ids}),
                      "episode_ids": ids,
                      "note": args.data_note}


def _grasp(args: argparse.Namespace) -> int:
    from policies.errors import PolicyError
    from policies.grasp.pipeline import dataset_path, grasp_dataset, train_grasp_policy
    from policies.grasp.synthesis import SynthesisConfig
    from policies.grasp.training import GraspTrainConfig
    from policies.runtime import limit_torch_threads

    limit_torch_threads(args.threads)
    progress = _progress(args)
    started = time.perf_counter()
    wider = {} if args.extra_objects is None else {"extra_objects_per_family": args.extra_objects}
    synthesis = SynthesisConfig(
        placements_per_object=args.placements, trials_per_placement=args.trials, seed=args.seed,
        **wider,
    )
    try:
        if args.dataset:
            from policies.grasp.dataset import GraspDataset

            dataset = GraspDataset.load(args.dataset)
        else:
            dataset = grasp_dataset(
                synthesis, args.robot, args.workers, args.resynthesize, progress)
        result = train_grasp_policy(
            dataset, GraspTrainConfig(epochs=args.epochs, seed=args.seed, threads=args.threads),
            Path(args.out) if args.out else None, progress,
        )
    except PolicyError as exc:
        print(f"tandem train grasp: {exc}", file=sys.stderr)
        return 1
    summary = {
        "dataset": args.dataset or str(dataset_path(synthesis, args.robot)),
        "synthesis": dataset.metadata.get("synthesis", {}),
        "training": asdict(result),
        "seconds": round(time.perf_counter() - started, 1),
    }
    summary["registered"] = _register(args, "grasp", Path(result.path), {
        "dataset": summary["dataset"], "synthesis": summary["synthesis"],
        "training": summary["training"],
    }, progress)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
    else:
        s = summary["synthesis"]
        print(f"\ngrasp training: {result.n_grasps} grasps over {result.n_objects} objects "
              f"(synthesis: {s.get('successes')} lifted / {s.get('lift_tests')} tests / "
              f"{s.get('samples')} samples), {summary['seconds']} s")
        print(f"final loss {result.final_loss:.4f} "
              f"(reconstruction {result.final_reconstruction:.4f}, "
              f"kl {result.final_kl:.3f}) -> {result.path} ({result.version})")
        if summary["registered"] is not None:
            print(f"registered {summary['registered']['label']}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `tandem train switcher`, `grasp`, `hand` and `policy`."""
    train = subparsers.add_parser(
        "train", help="train the switcher or the grasp policy and register the new version")
    which = train.add_subparsers(dest="policy", metavar="POLICY", required=True)

    sw = which.add_parser("switcher",
                          help="neural switcher (default model and Table III ablations)")
    sw.add_argument("--data", choices=("storage", "sim"), default="storage",
                    help="assist-manual episodes recorded through the server (`tandem collect "
                         "switcher`, or operators' sessions), read from its database + store, "
                         "as the shipped checkpoints were trained (storage, the default); or "
                         "simulated approaches generated on the spot, for development (sim)")
    sw.add_argument("--from-db", dest="data", action="store_const", const="storage",
                    help="same as --data storage")
    sw.add_argument("--episodes", type=int, default=200,
                    help="--data sim: simulated episodes to generate")
    sw.add_argument("--variant", default="all",
                    choices=("all", "default", "camera_frame", "mean_point", "ee_pose"))
    sw.add_argument("--epochs", type=int, default=40)
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--task", default="pick_place")
    sw.add_argument("--robot", default="xarm7_ability")
    sw.add_argument("--workers", type=int, default=2, help="simulation processes")
    sw.add_argument("--threads", type=int, default=1, help="torch threads")
    sw.add_argument("--regenerate", action="store_true", help="ignore cached simulated episodes")
    sw.add_argument("--out-dir", help="checkpoint directory (default: policies/checkpoints)")
    sw.add_argument("--data-note", default=None,
                    help="free-text provenance of the stored episodes, kept in the checkpoint "
                         "metadata (e.g. the collect command that recorded them)")
    sw.add_argument("--max-frame-error", type=_frames, default=None, metavar="FRAMES",
                    help="register the default model only if its held-out abs frame error is "
                         "at most this (default: Neural Teleop's 5.67); otherwise write the "
                         "files, say why, and exit 1")
    sw.add_argument("--json", action="store_true", help="print the summary as JSON")
    sw.set_defaults(func=_switcher)

    gr = which.add_parser("grasp", help="CVAE grasp policy (synthesis + lift tests, then training)")
    gr.add_argument("--dataset", help="train on this grasp dataset (.npz) instead of synthesising")
    gr.add_argument("--placements", type=int, default=4, help="placements per train object")
    gr.add_argument("--trials", type=int, default=24, help="grasp trials per placement")
    gr.add_argument("--extra-objects", type=_count, default=None, metavar="N",
                    help="also synthesise over N generated shapes per family that sessions never "
                         "offer (sim.objects.synthesis_objects; default 4, as the shipped "
                         "checkpoint; 0: the train split only)")
    gr.add_argument("--resynthesize", action="store_true", help="ignore a cached synthesis")
    gr.add_argument("--epochs", type=int, default=150)
    gr.add_argument("--seed", type=int, default=0)
    gr.add_argument("--robot", default="xarm7_ability")
    gr.add_argument("--workers", type=int, default=2, help="simulation processes")
    gr.add_argument("--threads", type=int, default=1, help="torch threads")
    gr.add_argument("--out", help="checkpoint path (default: policies/checkpoints/grasp.pt)")
    gr.add_argument("--json", action="store_true", help="print the summary as JSON")
    gr.set_defaults(func=_grasp)
    for parser in (sw, gr):
        add_training_store_arguments(parser)

    from server.commands.hand import add_hand_parser

    add_hand_parser(which, _register, _progress)  # `tandem train hand`

    from server.commands.task_policy import add_train_policy_parser

    add_train_policy_parser(which, _register, _progress)  # `tandem train policy`
