"""`tandem retrain --task T --dataset NAME|ID|HASH-PREFIX`: the task policy from a dataset version.

Fine-tunes the current version (``--init current``, the default: the promoted ``task_<T>``
version, what sessions run, else the shipped checkpoint) or trains a new one (``--init scratch``) on
the version's steps, sampled ``--weighting iwr`` (default: the human's corrections carry half the
sampling mass), ``sirius`` (IWR, and the pre-intervention steps down-weighted) or ``uniform``
(`policies.task.weighting`); ``--dagger-weight W`` turns on the loss term on the policy's
recorded proposals (`policies.task.losses`). The result is registered as the next version
(never promoted), with its training run (`server.training.retrain`).

The output is a contract (the scheduler, `server.retraining.job`, reads it): stdout carries
``progress <done>/<total> <text>`` lines, and its LAST line is one JSON object with
``policy_version_id``, ``label``, ``dataset_hash`` and ``metrics``; exit 0 on success, 2 for a
dataset below ``--min-episodes`` / ``--min-steps`` (the message, on stderr, says what it holds
and what is needed; nothing is registered), 1 for any other refusal or failure.

Data-parallel: ``--nproc N`` runs it under torchrun on N local processes (CUDA + NCCL where the
processes see GPUs, gloo on the CPU otherwise); ``torchrun --nproc_per_node N -m server.cli
retrain ...`` (or several hosts' torchrun with a rendezvous) does the same. Only rank 0 prints,
writes and registers; every rank must end with the same weights.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from server.commands.training_store import add_training_store_arguments

TOO_SMALL = 2


def register(subparsers: argparse._SubParsersAction) -> None:
    from policies.task.weighting import WEIGHTINGS
    from server.training.retrain import DEFAULT_MIN_EPISODES, DEFAULT_MIN_STEPS

    parser = subparsers.add_parser(
        "retrain", help="retrain the task policy on a dataset version (tandem datasets freeze): "
                        "fine-tuned or from scratch, corrections weighted first")
    parser.add_argument("--task", default="pick_place")
    parser.add_argument("--robot", default="xarm7_ability")
    parser.add_argument("--dataset", required=True,
                        help="the dataset version: name, id or content-hash prefix")
    parser.add_argument("--init", choices=("current", "scratch"), default="current",
                        help="fine-tune the current version (default) or start anew")
    parser.add_argument("--weighting", choices=WEIGHTINGS, default="iwr",
                        help="step sampling: iwr (corrections half the mass, default), sirius "
                             "(iwr + pre-intervention steps at 0.1), uniform")
    parser.add_argument("--dagger-weight", type=float, default=0.0,
                        help="weight of the loss term on the policy's recorded proposals on "
                             "the human's steps (0: off)")
    parser.add_argument("--epochs", type=int, default=None,
                        help="default 20 fine-tuning, 40 from scratch")
    parser.add_argument("--learning-rate", type=float, default=None,
                        help="default 3e-4 fine-tuning, 1e-3 from scratch")
    parser.add_argument("--batch-size", type=int, default=256)
    parser.add_argument("--members", type=int, default=5,
                        help="ensemble members (scratch; a fine-tune keeps its parent's)")
    parser.add_argument("--input-noise", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1, help="torch threads per process")
    parser.add_argument("--min-episodes", type=int, default=DEFAULT_MIN_EPISODES)
    parser.add_argument("--min-steps", type=int, default=DEFAULT_MIN_STEPS)
    parser.add_argument("--out", help="also keep the checkpoint at this path")
    parser.add_argument("--also", type=_names, default=(), metavar="switcher,grasp",
                        help="also retrain these where data of theirs accumulated (the "
                             "switcher: --switcher-min-new new hand-over episodes since its "
                             "newest version; registered, not promoted)")
    parser.add_argument("--switcher-min-new", type=int, default=20)
    parser.add_argument("--switcher-epochs", type=int, default=None,
                        help="default: the shipped recipe's (40)")
    parser.add_argument("--switcher-max-frame-error", type=float, default=None,
                        help="the switcher's gate, held-out abs frame error (default 5.67, "
                             "as tandem train switcher)")
    parser.add_argument("--nproc", type=int, default=1,
                        help="data-parallel processes on this host (runs under torchrun)")
    add_training_store_arguments(parser)
    parser.set_defaults(func=_retrain)


def _names(text: str) -> tuple[str, ...]:
    from server.training.companions import COMPANIONS

    names = tuple(dict.fromkeys(p.strip() for p in text.split(",") if p.strip()))
    unknown = sorted(set(names) - set(COMPANIONS))
    if unknown:
        raise argparse.ArgumentTypeError(f"unknown {unknown}; one of {', '.join(COMPANIONS)}")
    return names


def _retrain(args: argparse.Namespace) -> int:
    if args.nproc > 1 and int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return _launch(args)
    return _run(args)


def _request(args: argparse.Namespace) -> Any:
    from server.training.retrain import RetrainRequest

    return RetrainRequest(
        task=args.task, robot=args.robot, dataset=args.dataset, init=args.init,
        weighting=args.weighting, epochs=args.epochs, learning_rate=args.learning_rate,
        batch_size=args.batch_size, seed=args.seed, members=args.members,
        dagger_weight=args.dagger_weight, input_noise=args.input_noise, threads=args.threads,
        min_episodes=args.min_episodes, min_steps=args.min_steps,
        database_url=args.database_url, object_store_url=args.object_store_url,
        register=not args.no_register, out=Path(args.out) if args.out else None,
        also=args.also, switcher_min_new=args.switcher_min_new,
        switcher_epochs=args.switcher_epochs,
        switcher_max_frame_error=args.switcher_max_frame_error)


def _precheck(args: argparse.Namespace) -> int | None:
    """Before starting processes: the version exists, is this task's and is big enough (the
    exit status the contract promises, which torchrun would not pass through)."""
    from server.policies.storage_access import open_server_storage
    from server.training.retrain import (
        DatasetTooSmall,
        RetrainRefused,
        check_version,
        find_version,
    )
    from storage.errors import StorageError

    try:
        database, _ = open_server_storage(args.database_url, args.object_store_url)
        try:
            check_version(find_version(database, args.dataset), _request(args))
        finally:
            database.close()
    except DatasetTooSmall as exc:
        print(f"tandem retrain: {exc}", file=sys.stderr)
        return TOO_SMALL
    except (RetrainRefused, StorageError) as exc:
        print(f"tandem retrain: {exc}", file=sys.stderr)
        return 1
    return None


def _launch(args: argparse.Namespace) -> int:
    """This command again under torchrun, `--nproc` processes on this host."""
    refused = _precheck(args)
    if refused is not None:
        return refused
    argv = list(sys.argv[1:]) if sys.argv[1:2] == ["retrain"] else _argv(args)
    argv = _without_nproc(argv)
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone",
               f"--nproc_per_node={args.nproc}", "-m", "server.cli", *argv]
    print(f"progress 0/1 starting {args.nproc} processes under torchrun", flush=True)
    return subprocess.call(command)


def _without_nproc(argv: list[str]) -> list[str]:
    out: list[str] = []
    skip = False
    for item in argv:
        if skip:
            skip = False
            continue
        if item == "--nproc":
            skip = True
            continue
        if item.startswith("--nproc="):
            continue
        out.append(item)
    return out


def _argv(args: argparse.Namespace) -> list[str]:
    """The command line of `args` (when called in-process, not from the console script)."""
    out = ["retrain", "--task", args.task, "--robot", args.robot, "--dataset", args.dataset,
           "--init", args.init, "--weighting", args.weighting, "--dagger-weight",
           str(args.dagger_weight), "--batch-size", str(args.batch_size), "--members",
           str(args.members), "--input-noise", str(args.input_noise), "--seed", str(args.seed),
           "--threads", str(args.threads), "--min-episodes", str(args.min_episodes),
           "--min-steps", str(args.min_steps)]
    if args.also:
        out += ["--also", ",".join(args.also), "--switcher-min-new", str(args.switcher_min_new)]
    for flag, value in (("--epochs", args.epochs), ("--learning-rate", args.learning_rate),
                        ("--switcher-epochs", args.switcher_epochs),
                        ("--switcher-max-frame-error", args.switcher_max_frame_error),
                        ("--out", args.out), ("--database-url", args.database_url),
                        ("--object-store-url", args.object_store_url)):
        if value is not None:
            out += [flag, str(value)]
    return out + (["--no-register"] if args.no_register else [])


def _run(args: argparse.Namespace) -> int:
    from policies.distributed import from_environment, shutdown
    from policies.errors import PolicyError
    from policies.runtime import limit_torch_threads
    from server.training.retrain import DatasetTooSmall, RetrainRefused, finite, retrain
    from sim.errors import SimError
    from storage.errors import StorageError

    limit_torch_threads(args.threads)
    parallel = from_environment()
    main = parallel.is_main

    def progress(done: int, total: int, text: str) -> None:
        print(f"progress {done}/{total} {text}", flush=True)

    try:
        result = retrain(_request(args), parallel, progress)
    except DatasetTooSmall as exc:
        if main:
            print(f"tandem retrain: {exc}", file=sys.stderr)
        return TOO_SMALL
    except (RetrainRefused, PolicyError, SimError, StorageError) as exc:
        print(f"tandem retrain{'' if main else f' (rank {parallel.rank})'}: {exc}",
              file=sys.stderr)
        return 1
    finally:
        shutdown(parallel)
    if not main:
        return 0
    _summary(result)
    print(json.dumps(finite(result.contract()), separators=(",", ":")), flush=True)
    return 0


def _summary(result: Any) -> None:
    """The human summary, on stderr: stdout's last line belongs to the JSON result."""
    m = result.metrics
    held = m.get("held_out") or {}
    mass = ", ".join(f"{k} {v:.2f}" for k, v in (m["sampling"].get("mass") or {}).items())
    print(f"\nretrained {result.label or '(not registered)'} from {m['init']['mode']}"
          f"{' ' + m['init']['from'] if m['init']['from'] else ''} on dataset "
          f"{m['dataset']['name']} ({result.dataset_hash[:12]}): {m['n_train']} train / "
          f"{m['n_held_out']} held-out segments, {m['train_steps']} steps; weighting "
          f"{m['weighting']} (mass: {mass}); {m['processes']} process(es) on {m['device']}; "
          f"training {m['train_seconds']} s, all {round(result.seconds, 1)} s", file=sys.stderr)
    if held:
        print(f"held-out next step: {held['arm_position_rms_mm']:.2f} mm RMS, hand "
              f"{held['hand_rms_rad']:.4f} rad RMS, closure {held['closure_accuracy']:.3f}",
              file=sys.stderr)
