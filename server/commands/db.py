"""``tandem db upgrade`` / ``tandem db current``: the database schema from the command line.

Both default to the database the server would use (``TANDEM_DATABASE_URL``, else the SQLite
file in ``TANDEM_DATA_DIR``); ``--url`` points them anywhere else.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from sqlalchemy import make_url

from storage.db import current_revision, head_revision, resolve_database_url, upgrade_database
from storage.errors import StorageError


def register(subparsers: Any) -> None:
    """Add ``db upgrade`` and ``db current`` to the ``tandem`` command line."""
    parser = subparsers.add_parser("db", help="database schema: upgrade, current revision")
    commands = parser.add_subparsers(dest="db_command", metavar="SUBCOMMAND", required=True)
    upgrade = commands.add_parser("upgrade", help="upgrade the schema to the latest revision")
    upgrade.add_argument("--revision", default="head", help="target revision (default: head)")
    current = commands.add_parser("current", help="print the schema revision and the head")
    for sub in (upgrade, current):
        sub.add_argument("--url", help="database URL (default: the server's database)")
        sub.add_argument("--data-dir", type=Path, help="data directory (default: TANDEM_DATA_DIR)")
    upgrade.set_defaults(func=_upgrade)
    current.set_defaults(func=_current)


def _database_url(args: argparse.Namespace) -> str:
    if args.url:
        return resolve_database_url(args.url, None)
    if args.data_dir is not None:
        return resolve_database_url(None, args.data_dir)
    # Imported here so that `tandem --help` does not need the server's settings to validate.
    from server.settings import TandemSettings

    settings = TandemSettings()
    return resolve_database_url(settings.database_url, settings.data_dir)


def _shown(url: str) -> str:
    return make_url(url).render_as_string(hide_password=True)


def _upgrade(args: argparse.Namespace) -> int:
    try:
        url = _database_url(args)
        before = current_revision(url)
        after = upgrade_database(url, args.revision)
    except StorageError as exc:
        print(f"tandem db upgrade: {exc}", file=sys.stderr)
        return 1
    if before == after:
        print(f"{_shown(url)}: already at {after}")
    else:
        print(f"{_shown(url)}: upgraded {before or 'empty database'} -> {after}")
    return 0


def _current(args: argparse.Namespace) -> int:
    try:
        url = _database_url(args)
        current, head = current_revision(url), head_revision()
    except StorageError as exc:
        print(f"tandem db current: {exc}", file=sys.stderr)
        return 1
    state = "up to date" if current == head else "needs `tandem db upgrade`"
    print(f"{_shown(url)}: at {current or 'no revision'}, head {head} ({state})")
    return 0
