"""`tandem operator --sim`: a simulated human operator against a running Tandem server.

It creates a session over REST (or joins one with ``--session ID --token T``), connects to the
operator WebSocket and plays ``--episodes N`` episodes, printing one progress line per episode
on stderr and a summary on stdout (``--json``: one JSON object). Exit status: 0 when every
episode ran, whatever the task outcome; 1 when an episode could not run (connection, protocol or
server error); 2 for bad arguments.

This module only wires the CLI to :mod:`clients.sim_operator`; it imports nothing of the server.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import sys

from clients.session.errors import ClientError
from clients.sim_operator import SKILLS, OperatorConfig, run_operator
from clients.sim_operator.devices import DEVICES
from clients.sim_operator.episode import EpisodeLimits, EpisodeResult
from clients.sim_operator.plans import LAYOUTS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "operator",
        help="run a simulated operator against a server",
        description="Stand in for a human operator: speak the real protocol over a real socket "
                    "and do the task with human-like motion.",
    )
    parser.add_argument("--sim", action="store_true", required=True,
                        help="use a simulated operator (the only kind this command runs)")
    parser.add_argument("--server", default="http://127.0.0.1:8000", help="server base URL")
    parser.add_argument("--api-key", default=None,
                        help="API key for the REST calls (default: TANDEM_API_KEY)")
    parser.add_argument("--operator", default=OperatorConfig.operator,
                        help="operator name of a created session (an operator key's own name)")
    parser.add_argument("--task", default="pick_place", choices=sorted(LAYOUTS))
    parser.add_argument("--robot", default=None, help="robot name (default: the server's)")
    parser.add_argument("--mode", default="teleop", help="session mode (default: teleop)")
    parser.add_argument("--device", default="controller", choices=sorted(DEVICES))
    parser.add_argument("--episodes", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0,
                        help="session seed (episode i uses seed + i) and the operator's own RNG")
    parser.add_argument("--skill", default="expert", choices=sorted(SKILLS))
    parser.add_argument("--rate", type=float, default=30.0, help="input stream rate in Hz")
    parser.add_argument("--session", default=None, help="join this session instead of creating one")
    parser.add_argument("--token", default=None, help="operator token of --session")
    parser.add_argument("--auth", choices=("header", "hello"), default="header",
                        help="send the token as an Authorization header or inside hello")
    parser.add_argument("--binary", action="store_true", help="use the compact binary encoding")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON")
    parser.add_argument("--patience", type=float, default=EpisodeLimits.patience_s,
                        help="seconds the operator tries an episode before ending it")
    parser.add_argument("--keep-session", action="store_true",
                        help="do not end a session this command created")
    parser.add_argument("-v", "--verbose", action="store_true")
    parser.set_defaults(func=run_command)


def run_command(args: argparse.Namespace) -> int:
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    logging.getLogger("httpx").setLevel(logging.WARNING)  # one line per status poll is noise
    try:
        config = OperatorConfig(
            server=args.server, api_key=args.api_key, operator=args.operator, task=args.task,
            robot=args.robot, mode=args.mode,
            device=args.device, episodes=args.episodes, seed=args.seed, skill=args.skill,
            binary=args.binary, auth=args.auth, rate_hz=args.rate, session_id=args.session,
            token=args.token, end_session=not args.keep_session,
            limits=EpisodeLimits(patience_s=args.patience),
        )
    except ClientError as exc:
        print(f"tandem operator: {exc}", file=sys.stderr)
        return 2

    def progress(index: int, result: EpisodeResult) -> None:
        steps = "" if result.steps is None else f", {result.steps} steps"
        print(f"episode {index + 1}/{config.episodes}: {result.outcome}"
              f" ({result.reason}) in {result.wall_s:.1f} s{steps}, "
              f"{result.plan.grasp_attempts} grasp attempt(s)", file=sys.stderr, flush=True)

    def status(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    summary = asyncio.run(run_operator(config, progress, status))
    if args.json:
        print(json.dumps(summary.as_dict(), indent=2))
    else:
        print(summary.text())
    return 0 if summary.ok else 1
