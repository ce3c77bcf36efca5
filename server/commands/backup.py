"""``tandem backup create|restore|verify``: a deployment's database and object store, saved and
put back (`storage.backup`; docs/deployment.md, "Backups").

All three use the server's settings (``TANDEM_DATABASE_URL``, ``TANDEM_OBJECT_STORE_URL``,
``TANDEM_DATA_DIR``) unless ``--database-url`` / ``--object-store-url`` say otherwise. Restore
into a deployment whose servers are stopped: a server writing meanwhile would mix its rows with
the restored ones.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from sqlalchemy import make_url
from sqlalchemy.exc import SQLAlchemyError

from storage.errors import StorageError


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("backup", help="back up, restore and verify the database and "
                                   "object store of a deployment")
    commands = parser.add_subparsers(dest="backup_command", metavar="SUBCOMMAND", required=True)
    create = commands.add_parser("create", help="dump the database and copy every recording and "
                                 "checkpoint into a new directory")
    create.add_argument("directory", type=Path, help="where to write the backup (new or empty)")
    restore = commands.add_parser("restore", help="put a backup back (stop the servers first), "
                                  "then verify it")
    restore.add_argument("directory", type=Path, help="a directory `backup create` wrote")
    verify = commands.add_parser("verify", help="check that every indexed episode's recording "
                                 "is stored, readable and holds its steps")
    for sub in (create, restore, verify):
        sub.add_argument("--database-url", help="default: the server's database")
        sub.add_argument("--object-store-url", help="default: the server's object store")
    create.set_defaults(func=_create)
    restore.set_defaults(func=_restore)
    verify.set_defaults(func=_verify)


def _locations(args: argparse.Namespace) -> tuple[str, str]:
    from server.settings import TandemSettings

    overrides = {k: v for k, v in (("database_url", args.database_url),
                                   ("object_store_url", args.object_store_url)) if v}
    settings = TandemSettings(**overrides)  # type: ignore[arg-type]
    assert settings.database_url is not None and settings.object_store_url is not None
    return settings.database_url, settings.object_store_url


def _say(text: str) -> None:
    print(f"  {text}", flush=True)


def _shown(url: str) -> str:
    return make_url(url).render_as_string(hide_password=True)


def _create(args: argparse.Namespace) -> int:
    from storage.backup import create_backup
    from storage.objectstore import open_object_store

    database_url, store_url = _locations(args)
    started = time.monotonic()
    print(f"backing up {_shown(database_url)} and {store_url} into {args.directory}")
    try:
        manifest = create_backup(database_url, open_object_store(store_url), args.directory, _say)
    except StorageError as exc:
        print(f"backup failed: {exc}", file=sys.stderr)
        return 1
    print(f"backup written: {args.directory} ({manifest.database_backend} database, "
          f"{len(manifest.objects)} objects, {manifest.object_bytes / 1e6:.1f} MB) "
          f"in {time.monotonic() - started:.1f} s")
    return 0


def _verify_report(database_url: str, store_url: str) -> int:
    from storage.backup import verify_deployment
    from storage.db import Database
    from storage.objectstore import open_object_store

    database = Database.open(database_url)
    try:
        report = verify_deployment(database, open_object_store(store_url), _say)
    finally:
        database.engine.dispose()
    for problem in report.problems:
        print(f"  problem: {problem}")
    verdict = "ok" if report.ok else f"{len(report.problems)} problem(s)"
    print(f"verify: {verdict}: {report.episodes} episodes, {report.recordings_checked} "
          f"recordings read back, {report.steps} steps")
    return 0 if report.ok else 1


def _restore(args: argparse.Namespace) -> int:
    from storage.backup import restore_backup
    from storage.objectstore import open_object_store

    database_url, store_url = _locations(args)
    print(f"restoring {args.directory} into {_shown(database_url)} and {store_url}")
    try:
        manifest = restore_backup(args.directory, database_url, open_object_store(store_url),
                                  _say)
    except StorageError as exc:
        print(f"restore failed: {exc}", file=sys.stderr)
        return 1
    print(f"restored {len(manifest.objects)} objects and the database of "
          f"{manifest.created_at}; verifying")
    return _verify_report(database_url, store_url)


def _verify(args: argparse.Namespace) -> int:
    database_url, store_url = _locations(args)
    try:
        return _verify_report(database_url, store_url)
    except (StorageError, SQLAlchemyError) as exc:
        # An empty or foreign database has no episodes table: say so, without a traceback.
        print(f"verify failed: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 1
