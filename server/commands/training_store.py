"""The arguments every `tandem train` command shares: where it reads episodes and registers the
checkpoint it writes."""

from __future__ import annotations

import argparse


def add_training_store_arguments(parser: argparse.ArgumentParser) -> None:
    """``--database-url``, ``--object-store-url`` and ``--no-register``."""
    parser.add_argument("--database-url", help="where to read episodes and register the "
                        "checkpoint; default: the server's database")
    parser.add_argument("--object-store-url", help="default: the server's object store")
    parser.add_argument("--no-register", action="store_true",
                        help="write the checkpoint file only; do not register a version")
