"""``tandem bench <benchmark>``: performance measurements from the command line.

The subcommands come from `server.bench`: every module there that defines
``register_subcommand(subparsers)`` adds one (``modules`` today). A new benchmark is a new module
in `server.bench`; this file does not change.
"""

from __future__ import annotations

import importlib
import pkgutil
from typing import Any

from server import bench


def register(subparsers: Any) -> None:
    """Add ``bench`` and its discovered subcommands to the ``tandem`` command line."""
    parser = subparsers.add_parser(
        "bench",
        help="benchmarks: per-module latency (Table V) and the session loop's latency and capacity")
    benchmarks = parser.add_subparsers(dest="bench_command", metavar="BENCHMARK", required=True)
    for info in sorted(pkgutil.iter_modules(bench.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{bench.__name__}.{info.name}")
        register_subcommand = getattr(module, "register_subcommand", None)
        if register_subcommand is not None:
            register_subcommand(benchmarks)
