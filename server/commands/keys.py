"""``tandem keys create|list|revoke``: the server's API keys, straight in its database.

For the machine the server runs on (or one with its database and ``TANDEM_SECRET``): no running
server, no key needed, as `tandem db` (which is also how the first key of a PostgreSQL
deployment that binds a public address gets made). ``create`` prints the key on stdout, once;
the server keeps only its digest. Settings as the server's: ``TANDEM_DATA_DIR``,
``TANDEM_DATABASE_URL``, ``TANDEM_SECRET`` (else the data directory's generated secret).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from datetime import datetime
from typing import TYPE_CHECKING, Any

from protocol.vocabulary import Role

if TYPE_CHECKING:
    from server.auth.keyring import KeyRing
    from storage.db import ApiKey


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("keys", help="API keys: create, list, revoke",
                                   description=__doc__.split("\n\n")[0] if __doc__ else None)
    commands = parser.add_subparsers(dest="keys_command", metavar="SUBCOMMAND", required=True)
    create = commands.add_parser("create", help="issue a key and print it (shown only once)")
    create.add_argument("--role", required=True, choices=[r.value for r in Role])
    create.add_argument("--name", required=True,
                        help="who holds it; an operator key acts as the operator of this name")
    create.set_defaults(func=_create)
    listing = commands.add_parser("list", help="every key (never the keys themselves)")
    listing.add_argument("--active", action="store_true", help="leave revoked keys out")
    listing.add_argument("--json", action="store_true", help="one JSON array")
    listing.set_defaults(func=_list)
    revoke = commands.add_parser("revoke", help="revoke a key (its row stays, for the record)")
    revoke.add_argument("key_id", help="the key's id, as `tandem keys list` shows it")
    revoke.set_defaults(func=_revoke)


def _keyring() -> KeyRing:
    # Imported here so that `tandem --help` needs neither the settings nor the database.
    from server.auth.keyring import KeyRing
    from server.auth.secret import server_secret
    from server.settings import TandemSettings
    from storage.db import Database, upgrade_database

    settings = TandemSettings()
    assert settings.database_url is not None  # filled in by the settings validator
    secret = server_secret(settings)
    upgrade_database(settings.database_url)
    return KeyRing(Database.open(settings.database_url), secret)


def _row(row: ApiKey) -> dict[str, Any]:
    def when(value: datetime | None) -> str | None:
        return value.isoformat() if value is not None else None

    return {"id": str(row.id), "name": row.name, "role": str(row.role),
            "created_at": when(row.created_at), "last_used_at": when(row.last_used_at),
            "revoked_at": when(row.revoked_at)}


def _short(when: str | None) -> str:
    """An ISO time to the second, without the T; "-" for none."""
    return (when or "-")[:19].replace("T", " ")


def _failing(command: str, work: Callable[[], int]) -> int:
    from server.errors import ServerError
    from storage.errors import StorageError

    try:
        return int(work())
    except (ServerError, StorageError) as exc:
        print(f"tandem keys {command}: {exc}", file=sys.stderr)
        return 1


def _create(args: argparse.Namespace) -> int:
    def work() -> int:
        ring = _keyring()
        try:
            issued = ring.issue(args.name, args.role)
        finally:
            ring.database.close()
        print(f"created {issued.row.role} key {issued.row.id} for {issued.row.name!r}; it is "
              "shown only this once:", file=sys.stderr)
        print(issued.key)
        return 0

    return _failing("create", work)


def _list(args: argparse.Namespace) -> int:
    def work() -> int:
        ring = _keyring()
        try:
            rows = [_row(r) for r in ring.keys(include_revoked=not args.active)]
        finally:
            ring.database.close()
        if args.json:
            print(json.dumps(rows, indent=2))
            return 0
        print(f"{'id':<38}{'role':<10}{'name':<20}{'created (UTC)':<21}{'last used':<21}revoked")
        for row in rows:
            print(f"{row['id']:<38}{row['role']:<10}{row['name'][:19]:<20}"
                  f"{_short(row['created_at']):<21}{_short(row['last_used_at']):<21}"
                  f"{_short(row['revoked_at'])}")
        return 0

    return _failing("list", work)


def _revoke(args: argparse.Namespace) -> int:
    def work() -> int:
        ring = _keyring()
        try:
            row = ring.revoke(args.key_id)
        finally:
            ring.database.close()
        print(f"revoked key {row.id} ({row.role}, {row.name!r}) at {_row(row)['revoked_at']}")
        return 0

    return _failing("revoke", work)
