"""`tandem train policy` and `tandem eval policy`: the task policies (`policies.task`).

`train.py` and `eval.py` add these parsers to their own subcommands (this module has no
`register` of its own, so the CLI does not list it as a command); the helpers they share with
their other subcommands (progress lines, registration) are handed in, so all behave the same.

`tandem train policy --task T` trains T's behaviour-cloning policy on the successful episodes of
the ``--modes`` sessions (default teleop, assist-manual, assist-neural) recorded through the
server, read back from its database and object store (``TANDEM_*`` settings, or
``--database-url`` / ``--object-store-url``); ``--episodes N`` takes the first N. ``--data sim``
(development only) trains on scripted demonstrations generated in this process instead. The
checkpoint (default ``policies/checkpoints/task_<T>.pt``) is registered as the next
``task_<T>`` version unless ``--no-register``. ``--ablation`` also trains the plain network (no
arm/hand feature enhancement) on the same data, split and seed, writes it beside the checkpoint
(``*_plain.pt``, never registered) and prints both held-out metrics. Progress lines go to stdout
(stderr with ``--json``), then a summary.

`tandem eval policy --task T --seeds A-B` runs the policy autonomously in simulation, one episode
per seed, and prints its success rate with a Wilson 95 % interval and its uncertainty's
statistics; several ``--checkpoint`` files are compared on the same seeds.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from server.commands.training_store import add_training_store_arguments

if TYPE_CHECKING:
    from policies.task.dataset import Demonstration
    from policies.task.evaluation import Rollout
    from policies.task.policy import TaskPolicy
    from policies.task.training import TaskTrainConfig

Progress = Callable[[str], None]
Register = Callable[[argparse.Namespace, str, Path, dict[str, Any], Progress],
                    dict[str, Any] | None]


def _seeds(text: str) -> list[int]:
    """``A-B`` (inclusive) and/or comma-separated seeds."""
    seeds: list[int] = []
    try:
        for part in (p.strip() for p in text.split(",") if p.strip()):
            if "-" in part:
                low, high = (int(x) for x in part.split("-", 1))
                seeds += list(range(low, high + 1))
            else:
                seeds.append(int(part))
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds are A-B or a,b,c; not {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"no non-negative seeds in {text!r}")
    return seeds


def seeds_text(seeds: Sequence[int]) -> str:
    """`seeds` as `_seeds` reads them, consecutive runs as ``A-B``: ``22000-22049,23000-23049``."""
    runs: list[list[int]] = []
    for seed in seeds:
        if runs and seed == runs[-1][1] + 1:
            runs[-1][1] = seed
        else:
            runs.append([seed, seed])
    return ",".join(f"{a}-{b}" if b > a else str(a) for a, b in runs)


def add_train_policy_parser(which: argparse._SubParsersAction, register: Register,
                            progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem train policy` under `which` (the `tandem train` subcommands)."""
    from policies.task.constants import SIM_FIRST_SEED, TERMS

    tp = which.add_parser(
        "policy", help="task policy (arm + hand behaviour cloning, ensemble) from the successful "
                       "episodes in storage; --data sim: scripted demonstrations")
    tp.add_argument("--task", default="pick_place")
    tp.add_argument("--robot", default="xarm7_ability")
    tp.add_argument("--data", choices=("storage", "sim"), default="storage",
                    help="successful episodes recorded through the server, read from its "
                         "database + store (storage, the default); or scripted demonstrations "
                         "generated on the spot, for development (sim)")
    tp.add_argument("--modes", default="teleop,assist-manual,assist-neural",
                    help="comma-separated session modes whose successful episodes to learn from")
    tp.add_argument("--episodes", type=int, default=None,
                    help="storage: the first N successful episodes (default all); sim: scripted "
                         "attempts (default 40; only successes become demonstrations)")
    tp.add_argument("--sim-seed", type=int, default=SIM_FIRST_SEED,
                    help="--data sim: first seed of the scripted attempts")
    tp.add_argument("--object-input", choices=("auto", "points", "pose"), default="auto",
                    help="the target as its point cloud (PointNet) or its pose; auto: points "
                         "when the recordings hold clouds")
    tp.add_argument("--members", type=int, default=5, help="ensemble members")
    tp.add_argument("--chunk", type=int, default=10,
                    help="steps of actions predicted per step (executed by temporal ensembling)")
    tp.add_argument("--input-noise", type=float, default=0.3,
                    help="std of the Gaussian noise added to the inputs in training (standard "
                         "units; 0: none)")
    tp.add_argument("--no-enhance", action="store_true",
                    help="the plain network: no arm/hand feature enhancement")
    tp.add_argument("--ablation", action="store_true",
                    help="also train the plain network on the same data and seed (written "
                         "beside the checkpoint as *_plain.pt, not registered)")
    tp.add_argument("--no-loss", action="append", default=[], metavar="TERM",
                    help=f"switch a loss term off (repeatable or comma-separated): "
                         f"{', '.join(TERMS)}")
    tp.add_argument("--epochs", type=int, default=None, help="default: the config's (40)")
    tp.add_argument("--seed", type=int, default=0)
    tp.add_argument("--threads", type=int, default=1, help="torch threads")
    tp.add_argument("--out", help="checkpoint path (default: policies/checkpoints/task_<task>.pt)")
    tp.add_argument("--data-note", default=None,
                    help="free-text provenance of the stored episodes, kept in the metadata")
    tp.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_training_store_arguments(tp)
    tp.set_defaults(func=lambda args: _train_policy(args, register, progress(args)))


def _config(args: argparse.Namespace) -> TaskTrainConfig:
    from policies.task.losses import LossConfig
    from policies.task.model import NetConfig
    from policies.task.training import TaskTrainConfig

    off = [t.strip() for item in args.no_loss for t in item.split(",") if t.strip()]
    config = TaskTrainConfig(
        seed=args.seed, threads=args.threads, object_input=args.object_input,
        input_noise=args.input_noise,
        net=NetConfig(enhance=not args.no_enhance, members=args.members, chunk=args.chunk),
        losses=LossConfig().without(*off))
    return config if args.epochs is None else replace(config, epochs=args.epochs)


def _demonstrations(args: argparse.Namespace, progress: Progress
                    ) -> tuple[list[Demonstration], dict[str, Any]]:
    from policies.errors import DatasetError
    from policies.task.pipeline import sim_demonstrations, stored_demonstrations

    if args.data == "sim":
        return sim_demonstrations(args.task, args.robot, args.episodes or 40, args.sim_seed,
                                  progress)
    from server.policies.storage_access import open_server_storage

    modes = tuple(m for m in args.modes.split(",") if m)
    database, store = open_server_storage(args.database_url, args.object_store_url)
    try:
        demos, data = stored_demonstrations(database, store, args.task, args.robot, modes,
                                            args.episodes, progress)
    finally:
        database.close()
    if not demos:
        raise DatasetError(
            f"no successful {'/'.join(modes)} episodes of {args.task} on {args.robot} in "
            f"{database.url}: record some (`tandem eval modes --tasks {args.task} --cells "
            f"teleop-controller,assist-manual-vr --data-dir D`, then --database-url "
            f"sqlite:///D/tandem.db --object-store-url D), or train on scripted demonstrations "
            f"for development (--data sim)")
    data["note"] = args.data_note
    return demos, data


def _train_policy(args: argparse.Namespace, register: Register, progress: Progress) -> int:
    from policies.errors import PolicyError
    from policies.runtime import limit_torch_threads
    from policies.task.checkpoint import default_task_path, registry_kind
    from policies.task.pipeline import train_ablation, train_and_save
    from sim.errors import SimError
    from storage.errors import StorageError

    limit_torch_threads(args.threads)
    started = time.perf_counter()
    out = Path(args.out) if args.out else default_task_path(args.task)
    try:
        config = _config(args)
        demos, data = _demonstrations(args, progress)
        plain = None
        if args.ablation:
            result, plain = train_ablation(demos, data, args.task, args.robot, config, out,
                                           progress)
        else:
            result = train_and_save(demos, data, args.task, args.robot, config, out, progress)
    except (PolicyError, SimError, StorageError) as exc:
        print(f"tandem train policy: {exc}", file=sys.stderr)
        return 1
    report = result.report
    summary: dict[str, Any] = {
        "data": data, "demonstrations": len(demos), "training": asdict(report),
        "path": result.path, "version": result.version,
        "plain": None if plain is None else {"path": plain.path, "version": plain.version,
                                             "held_out": plain.report.held_out,
                                             "seconds": plain.report.seconds},
        "seconds": round(time.perf_counter() - started, 1),
    }
    summary["registered"] = register(args, registry_kind(args.task), Path(result.path), {
        "data": {k: v for k, v in data.items() if k != "episode_ids"},
        "held_out": report.held_out, "object_input": report.object_input}, progress)
    if args.json:
        print(json.dumps(summary, indent=2, default=str))
        return 0
    print(f"\ntask policy training ({args.task}, {args.robot}): {report.n_train} train / "
          f"{report.n_held_out} held-out demonstrations, {report.train_steps} train steps, "
          f"object input {report.object_input}, {summary['seconds']} s (training "
          f"{report.seconds:.1f} s)")
    rows = [("enhanced" if config.net.enhance else "plain", result)]
    if plain is not None:
        rows.append(("plain", plain))
    print("held-out next step: end-effector translation error (mm RMS), rotation (rad RMS), "
          "hand targets (rad RMS), cosine of the translation, closure accuracy, disagreement")
    print(f"{'network':<10}{'mm':>7}{'rot rad':>9}{'hand rad':>10}{'cos':>7}{'closure':>9}"
          f"{'disagr.':>9}  checkpoint")
    for name, r in rows:
        h = r.report.held_out
        if h:
            print(f"{name:<10}{h['arm_position_rms_mm']:>7.2f}{h['arm_rotation_rms_rad']:>9.4f}"
                  f"{h['hand_rms_rad']:>10.4f}{h['arm_direction_cos']:>7.3f}"
                  f"{h['closure_accuracy']:>9.3f}{h['uncertainty_mean']:>9.3f}  {r.path} "
                  f"({r.version}, {r.report.seconds:.0f} s)")
        else:
            print(f"{name:<10}{'no held-out demonstrations':>51}  {r.path} ({r.version})")
    if summary["registered"] is not None:
        print(f"registered {summary['registered']['label']}")
    return 0


def add_eval_policy_parser(which: argparse._SubParsersAction,
                           progress: Callable[[argparse.Namespace], Progress]) -> None:
    """Add `tandem eval policy` under `which` (the `tandem eval` subcommands)."""
    from policies.task.constants import REPORT_SEEDS, TUNING_SEEDS

    report, tuning = (f"{a}-{b}" for a, b in (REPORT_SEEDS, TUNING_SEEDS))
    ev = which.add_parser(
        "policy", help="task policy: autonomous success in simulation on held-out seeds (Wilson "
                       "95 %%) and its ensemble uncertainty on failures vs successes")
    ev.add_argument("--task", default="pick_place")
    ev.add_argument("--robot", default="xarm7_ability")
    ev.add_argument("--checkpoint", action="append", default=[],
                    help="task policy (default: policies/checkpoints/task_<task>.pt); repeat to "
                         "compare several on the same seeds")
    ev.add_argument("--seeds", type=_seeds, default=_seeds(report),
                    help=f"A-B or a,b,c (default {report}, the report seeds; tune on {tuning})")
    ev.add_argument("--max-steps", type=int, default=None,
                    help="step limit per episode (default 600: 30 s at 20 Hz)")
    ev.add_argument("--object-split", default="train", choices=("train", "held_out"))
    ev.add_argument("--grasp-handoff", action="store_true",
                    help="the task policy hands its grasps to the grasp policy, as autonomy "
                         "sessions with a grasp checkpoint do (policies.task.grasp_handoff)")
    ev.add_argument("--grasp-checkpoint", default=None,
                    help="grasp policy for --grasp-handoff (default: the shipped one)")
    ev.add_argument("--json", action="store_true")
    ev.set_defaults(func=lambda args: _eval_policy(args, progress(args)))


def _eval_policy(args: argparse.Namespace, progress: Progress) -> int:
    from policies.errors import PolicyError
    from policies.runtime import limit_torch_threads
    from policies.task.evaluation import MAX_STEPS, evaluate_policy
    from policies.task.grasp_handoff import load_grasp_handoff
    from policies.task.policy import TaskPolicy
    from sim.errors import SimError

    limit_torch_threads(1)
    started = time.perf_counter()
    paths = args.checkpoint or [None]
    try:
        policies = [TaskPolicy.load(p, args.task, args.robot) for p in paths]
        handoff = (load_grasp_handoff(args.grasp_checkpoint, args.robot)
                   if args.grasp_handoff else None)
        runs = [(policy, evaluate_policy(policy, args.seeds, args.max_steps or MAX_STEPS,
                                         args.object_split, progress, handoff))
                for policy in policies]
    except (PolicyError, SimError) as exc:
        print(f"tandem eval policy: {exc}", file=sys.stderr)
        return 1
    rows = [_row(policy, results) for policy, results in runs]
    seeds = seeds_text(args.seeds)
    paired = _paired(runs) if len(runs) > 1 else None
    if args.json:
        print(json.dumps({"task": args.task, "robot": args.robot, "seeds": args.seeds,
                          "grasp_handoff": handoff.version if handoff else None,
                          "object_split": args.object_split, "rows": rows, "paired": paired,
                          "episodes": [[r.as_dict() for r in results] for _, results in runs],
                          "seconds": round(time.perf_counter() - started, 1)}, indent=2))
        return 0
    print(f"\ntask policy, autonomous: {args.task} on {args.robot}, {len(args.seeds)} seeds "
          f"({seeds}), {args.object_split} objects")
    for row in rows:
        rate = row["success_rate"]
        print(f"\n{row['version']} ({row['path']})")
        print(f"  success {row['successes']}/{row['episodes']} = {100 * rate['estimate']:.0f} % "
              f"[Wilson 95 %: {100 * rate['low']:.0f}, {100 * rate['high']:.0f}]; mean steps to "
              f"success {row['mean_success_steps'] or '-'}")
        print(f"  failures: {', '.join(f'{k} {v}' for k, v in row['failures'].items()) or 'none'}")
        h = row["handoff"]
        if h is not None:
            print(f"  grasp hand-overs ({handoff.version if handoff else '-'}): {h['started']} "
                  f"started, {h['lifted']} lifted, {h['released']} released; failed: "
                  + (", ".join(f"{k} {v}" for k, v in h["failed"].items()) or "none")
                  + f"; {h['episodes_lifted_succeeded']}/{h['episodes_lifted']} episodes with "
                  "a lift succeeded")
        print("  by object, weakest first: " + ", ".join(
            f"{name} {t['successes']}/{t['episodes']}" for name, t in row["by_object"].items()))
        u = row["uncertainty"]
        print(f"  disagreement per step, failures / successes: all steps "
              f"{_fmt(u['mean_failure_steps'])} / {_fmt(u['mean_success_steps'])}; last "
              f"{u['window_steps']} steps {_fmt(u['mean_failure_last_window'])} / "
              f"{_fmt(u['mean_success_last_window'])}; AUROC of an episode's mean for failure "
              f"{_fmt(u['auroc_episode_mean'])}")
    if paired is not None:
        for p in paired:
            print(f"\npaired, {p['a']} vs {p['b']}: {p['only_a']} seeds only the first "
                  f"succeeded on, {p['only_b']} only the second (sign test p = {p['p']:.3f})")
    print(f"({round(time.perf_counter() - started)} s)")
    return 0


def _fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _row(policy: TaskPolicy, results: list[Rollout]) -> dict[str, Any]:
    from policies.task.evaluation import handoff_summary, uncertainty_summary
    from server.evaluation.by_object import policy_by_object
    from server.evaluation.stats import wilson_interval

    wins = [r for r in results if r.success]
    failures: dict[str, int] = {}
    for r in results:
        if not r.success:
            key = str(r.failure).split(":")[0]
            failures[key] = failures.get(key, 0) + 1
    return {"version": policy.version, "path": policy.path, "episodes": len(results),
            "successes": len(wins),
            "success_rate": wilson_interval(len(wins), len(results)).as_dict(),
            "mean_success_steps": round(sum(r.steps for r in wins) / len(wins)) if wins else None,
            "failures": failures, "uncertainty": uncertainty_summary(results),
            "handoff": (handoff_summary(results) if any(r.handoff_events for r in results)
                        else None),
            "by_object": {name: {"successes": t.successes, "episodes": t.episodes}
                          for name, t in policy_by_object(r.as_dict() for r in results).items()}}


def _paired(runs: list[tuple[TaskPolicy, list[Rollout]]]) -> list[dict[str, Any]]:
    """The first checkpoint against each other one, seed by seed (exact sign test)."""
    from scipy.stats import binomtest

    (first, base), out = runs[0], []
    for policy, results in runs[1:]:
        only_a = sum(a.success and not b.success for a, b in zip(base, results, strict=True))
        only_b = sum(b.success and not a.success for a, b in zip(base, results, strict=True))
        n = only_a + only_b
        out.append({"a": first.version, "b": policy.version, "only_a": only_a, "only_b": only_b,
                    "p": binomtest(only_a, n).pvalue if n else 1.0})
    return out
