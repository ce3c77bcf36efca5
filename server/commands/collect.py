"""`tandem collect switcher`: record assist-manual episodes through a real server for training.

Starts `tandem serve` on the data directory (default ``TANDEM_DATA_DIR``), runs ``--concurrency``
simulated operators in `assist-manual` until ``--episodes`` episodes are recorded, and prints
how many handed over to the grasp policy (the switcher's examples), how long it took and the
collection rate. Then ``tandem train switcher --from-db`` trains on them.

`tandem collect switcher-heldout` records again the held-out episodes of the shipped switcher
(same seeds and operators; `server.collect.heldout`) and writes their features to
``policies/checkpoints/switcher_heldout.npz``, what `tandem eval switcher` evaluates on.
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
from pathlib import Path
from types import FrameType


def _interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt  # so the server it started is stopped and its sessions closed


def _switcher(args: argparse.Namespace) -> int:
    from clients.sim_operator.assisted import AssistHabits
    from clients.sim_operator.errors import SimOperatorError
    from server.collect import CollectConfig, collect_switcher_episodes
    from server.errors import ServerError

    def progress(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    # SIGTERM (and SIGINT, which a shell ignores in background jobs) stop it cleanly.
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    try:
        config = CollectConfig(
            episodes=args.episodes, concurrency=args.concurrency, task=args.task,
            device=args.device, skill=args.skill, seed=args.seed, patience_s=args.patience,
            camera_jitter=args.camera_jitter,
            habits=AssistHabits(press_at=args.press_at, preshape_on_reach=args.preshape_on_reach,
                                press_lead_s=args.press_lead),
            data_dir=Path(args.data_dir) if args.data_dir else None,
            server_url=args.server, api_key=args.api_key,
        )
        report = collect_switcher_episodes(config, progress)
    except (ValueError, SimOperatorError, ServerError) as exc:
        print(f"tandem collect switcher: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(f"collected {report.episodes_run}/{report.episodes_requested} episodes "
              f"({report.handed_over if report.handed_over is not None else '?'} handed over, "
              f"{report.successes} succeeded) in {report.seconds:.0f} s "
              f"= {report.episodes_per_hour:.0f} episodes/hour over {len(report.sessions)} "
              f"sessions -> {report.data_dir or report.server_url}")
        for error in report.run_errors:
            print(f"run error: {error}")
    return 0 if not report.run_errors else 1


def _switcher_heldout(args: argparse.Namespace) -> int:
    from datetime import UTC, datetime

    from clients.sim_operator.errors import SimOperatorError
    from policies.checkpoints import load_checkpoint
    from policies.errors import PolicyError
    from policies.switcher.checkpoint import default_switcher_path
    from policies.switcher.heldout import HELDOUT_FEATURES_PATH
    from server.collect.heldout import collect_heldout, held_out_plan, write_heldout_features
    from server.errors import ServerError

    def progress(m: str) -> None:
        print(m, file=sys.stderr, flush=True)

    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    out = Path(args.out) if args.out else HELDOUT_FEATURES_PATH
    try:
        checkpoint = load_checkpoint(args.checkpoint or default_switcher_path(), "switcher")
        plan = held_out_plan(checkpoint.metadata)
        progress(f"[heldout] {len(plan)} held-out episodes of {checkpoint.version}")
        found, report = collect_heldout(plan, Path(args.data_dir), args.concurrency, progress,
                                        attempts=args.attempts)
        if not report.missing_seeds:
            command = (f"tandem collect switcher-heldout --data-dir {args.data_dir} "
                       f"--concurrency {args.concurrency} --attempts {args.attempts}")
            written = datetime.now(UTC).isoformat(timespec="seconds")
            write_heldout_features(out, plan, found, checkpoint.version, {
                "description": f"the held-out {len(plan)} of {checkpoint.version}, recorded "
                               f"again on {written[:10]} (same seeds and operators, new "
                               f"recordings: docs/benchmarks.md \"Table III out of the box\")",
                "made_by": command, "data_dir": report.data_dir, "written": written,
            })
            report.out, report.file_bytes = str(out), out.stat().st_size
    except (ValueError, PolicyError, SimOperatorError, ServerError) as exc:
        print(f"tandem collect switcher-heldout: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(f"recorded {report.recorded}/{report.planned} held-out seeds "
              f"({report.already_recorded} already in {report.data_dir}; "
              f"{report.episodes_played} episodes in "
              f"{report.sessions_played} sessions, {report.seconds:.0f} s)"
              + (f" -> {report.out} ({report.file_bytes / 1e6:.1f} MB)" if report.out else ""))
        if report.missing_seeds:
            print(f"no hand-over recorded for seeds {report.missing_seeds}: nothing written; run "
                  f"it again to retry them")
        for error in report.run_errors:
            print(f"run error: {error}")
    return 0 if report.out else 1


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `tandem collect switcher` and `tandem collect switcher-heldout`."""
    collect = subparsers.add_parser("collect", help="record training episodes through a server")
    which = collect.add_subparsers(dest="dataset", metavar="DATA", required=True)
    sw = which.add_parser("switcher", help="assist-manual episodes with simulated operators")
    sw.add_argument("--episodes", type=int, default=150)
    sw.add_argument("--concurrency", type=int, default=1, help="simultaneous operators/sessions")
    sw.add_argument("--task", default="pick_place")
    sw.add_argument("--device", default="controller", help="simulated operator device")
    sw.add_argument("--skill", default="expert", help="simulated operator skill")
    sw.add_argument("--seed", type=int, default=0)
    sw.add_argument("--patience", type=float, default=90.0,
                    help="seconds an operator tries an episode before ending it")
    sw.add_argument("--press-at", default="object", choices=("object", "hover", "pregrasp"),
                    help="where the operators press 'grasp' (see tandem eval modes --press-at); "
                         "assist-neural operators hold at the same point with tandem eval modes "
                         "--neural-hold-at object")
    sw.add_argument("--preshape-on-reach", action="store_true",
                    help="tracked hands form the grasp during the reach and press once it is "
                         "formed, as people reaching for an object do (controllers unaffected)")
    sw.add_argument("--press-lead", type=float, default=0.2, metavar="S",
                    help="press 'grasp' S seconds before the operator's own reach ends, as a "
                         "practised operator chains the press onto the reach (default 0.2; 0: "
                         "on seeing the robot arrive)")
    sw.add_argument("--camera-jitter", type=float, default=0.0, metavar="M",
                    help="re-mount the depth camera up to M metres from its spot at every "
                         "episode (default 0: fixed camera)")
    sw.add_argument("--data-dir", help="server data directory (default: TANDEM_DATA_DIR)")
    sw.add_argument("--server", help="use this running server (base URL) instead of starting one")
    sw.add_argument("--api-key", default=None,
                    help="API key for --server (default: TANDEM_API_KEY)")
    sw.add_argument("--json", action="store_true", help="print the report as JSON")
    sw.set_defaults(func=_switcher)

    ho = which.add_parser(
        "switcher-heldout", help="record the shipped switcher's held-out episodes again and "
                                 "write their features (what `tandem eval switcher` reads)",
        description="Plays, through a real server, the seeds and operators of the held-out "
                    "episodes named in the switcher checkpoint's metadata (the 80 of the 400 "
                    "recordings the shipped switcher was measured on), then writes their "
                    "per-frame features to a compact .npz. Seeds already recorded in the data "
                    "directory are not played again, so an interrupted run resumes.")
    ho.add_argument("--checkpoint", help="switcher checkpoint whose held-out episodes to record "
                                         "(default: policies/checkpoints/switcher.pt)")
    ho.add_argument("--data-dir", default=".tandem/switcher_heldout/data",
                    help="server data directory for the recordings (default: %(default)s)")
    ho.add_argument("--concurrency", type=int, default=2, help="simultaneous sessions")
    ho.add_argument("--attempts", type=int, default=2,
                    help="passes over the seeds that recorded no hand-over (default 2)")
    ho.add_argument("--out",
                    help="feature file (default: policies/checkpoints/switcher_heldout.npz)")
    ho.add_argument("--json", action="store_true", help="print the report as JSON")
    ho.set_defaults(func=_switcher_heldout)
