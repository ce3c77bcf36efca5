"""`tandem policies list|promote|pin|unpin|rollback|history`: the registered policy versions,
which one new episodes run, and changing it.

Per kind the *promoted* version is what a new episode runs (running sessions pick it up at
their next episode); with none promoted the shipped checkpoint (``kind@shipped+<sha256[:8]>``)
is. A pinned kind keeps its version until unpinned: the retraining gate does not promote over
it. Works on the server's database (``TANDEM_*`` settings or ``--database-url``).
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

KINDS = ("grasp", "switcher")


def _headline(kind: str, metrics: dict[str, Any]) -> str:
    """One number that says how good a version is, for the table."""
    if kind == "switcher":
        row = (metrics.get("table_iii") or {}).get("default") or {}
        if "abs_frame_error" in row:
            return f"held-out abs frame error {row['abs_frame_error']:.2f}"
    if kind == "grasp":
        training = metrics.get("training") or {}
        if "final_loss" in training:
            return f"final loss {training['final_loss']:.4f}"
    return ""


def policy_rows(kind: str | None = None, database_url: str | None = None) -> list[dict[str, Any]]:
    """Every version (oldest first) plus a shipped row per kind; ``current`` marks the one
    a new session runs."""
    from policies.checkpoints import default_checkpoint_path
    from server.policies.storage_access import open_server_storage
    from server.policies.versions import shipped_label
    from storage.db import list_policy_versions
    from storage.db.releases import list_releases

    database, _ = open_server_storage(database_url)
    try:
        with database.read() as tx:
            versions = list_policy_versions(tx, kind=kind)
            releases = {r.kind: r for r in list_releases(tx)}
            registered: list[dict[str, Any]] = [{
                "kind": v.kind, "label": v.label, "version": v.version,
                "checkpoint_key": v.checkpoint_key, "created_at": v.created_at.isoformat(),
                "parent": None, "parent_id": str(v.parent_id) if v.parent_id else None,
                "id": str(v.id), "metrics": v.metrics, "current": False, "pinned": False,
            } for v in versions]
    finally:
        database.close()
    labels = {row["id"]: row["label"] for row in registered}
    for row in registered:
        row["parent"] = labels.get(row.pop("parent_id") or "")
    rows: list[dict[str, Any]] = []
    for name in sorted({*(r["kind"] for r in registered), *([kind] if kind else KINDS)}):
        own = [r for r in registered if r["kind"] == name]
        shipped = default_checkpoint_path(name)
        release = releases.get(name)
        promoted = None if release is None or release.promoted_version_id is None else str(
            release.promoted_version_id)
        pinned = bool(release is not None and release.pinned)
        rows.append({"kind": name, "label": shipped_label(name, shipped), "version": 0,
                     "checkpoint_key": None, "path": str(shipped), "exists": shipped.is_file(),
                     "created_at": None, "parent": None, "metrics": {},
                     "current": promoted is None, "pinned": pinned and promoted is None})
        for row in own:
            row["current"] = row["id"] == promoted
            row["pinned"] = pinned and row["current"]
        rows.extend(own)
    return rows


def _list(args: argparse.Namespace) -> int:
    from storage.errors import StorageError

    try:
        rows = policy_rows(args.kind, args.database_url)
    except StorageError as exc:
        print(f"tandem policies list: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print(f"{'':2}{'label':<20}{'created (UTC)':<22}{'parent':<14}{'checkpoint':<42}metric")
    for row in rows:
        mark = ("P " if row["pinned"] else "* ") if row["current"] else "  "
        created = (row["created_at"] or "")[:19].replace("T", " ")
        where = row["checkpoint_key"] or (row["path"] if row["exists"] else "(no shipped file)")
        print(f"{mark}{row['label']:<20}{created:<22}{row['parent'] or '-':<14}{where:<42}"
              f"{_headline(row['kind'], row['metrics'])}")
    print("\n* = what a new episode runs (the promoted version, else the shipped file); "
          "P = the same, pinned")
    return 0


def _change(args: argparse.Namespace) -> int:
    import getpass

    from server.policies.promotion import change_release
    from server.policies.storage_access import open_server_storage
    from storage.errors import StorageError

    try:
        database, _ = open_server_storage(args.database_url)
        try:
            done = change_release(database, args.policies_command, args.kind,
                                  getattr(args, "version", None),
                                  actor=f"cli:{getpass.getuser()}", reason=args.reason)
        finally:
            database.close()
    except StorageError as exc:
        print(f"tandem policies {args.policies_command}: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(done, indent=2))
    else:
        pin = " (pinned)" if done["pinned"] else ""
        print(f"{done['kind']}: {done['event']['action']}; new episodes run "
              f"{done['promoted']}{pin} (was {done['event']['previous']})")
    return 0


def _history(args: argparse.Namespace) -> int:
    from server.policies.promotion import release_history
    from server.policies.storage_access import open_server_storage
    from storage.errors import StorageError

    try:
        database, _ = open_server_storage(args.database_url)
        try:
            events = release_history(database, args.kind, args.limit)
        finally:
            database.close()
    except StorageError as exc:
        print(f"tandem policies history: {exc}", file=sys.stderr)
        return 1
    if args.json:
        print(json.dumps(events, indent=2))
        return 0
    for e in events:
        print(f"{e['created_at'][:19].replace('T', ' ')}  {e['action']:<12}{e['version']:<22}"
              f"(was {e['previous']})  {e['actor'] or '-'}  {e['reason'] or ''}")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `tandem policies list`."""
    parser = subparsers.add_parser(
        "policies", help="policy versions: list, promote, pin, unpin, rollback, history")
    which = parser.add_subparsers(dest="policies_command", metavar="SUBCOMMAND", required=True)
    listing = which.add_parser("list", help="registered versions and the shipped fallback")
    listing.add_argument("--kind", help="only this policy kind (grasp, switcher, ...)")
    listing.add_argument("--database-url", help="default: the server's database")
    listing.add_argument("--json", action="store_true", help="print the rows as JSON")
    listing.set_defaults(func=_list)
    helps = {"promote": "make a registered version what new episodes run",
             "pin": "pin a version (default: the promoted one); the gate will not replace it",
             "unpin": "let the retraining gate promote again",
             "rollback": "return to the version promoted before (or to VERSION)"}
    for action, text in helps.items():
        change = which.add_parser(action, help=text)
        change.add_argument("kind", help="policy kind: task_pick_place, grasp, switcher, ...")
        if action == "promote":
            change.add_argument("version", help="its id, kind@N or N")
        elif action in ("pin", "rollback"):
            change.add_argument("version", nargs="?",
                                help="its id, kind@N or N (rollback: also 'shipped')")
        change.add_argument("--reason", help="why, for the history")
        change.add_argument("--database-url", help="default: the server's database")
        change.add_argument("--json", action="store_true", help="print the result as JSON")
        change.set_defaults(func=_change)
    history = which.add_parser("history", help="promotions, refusals, pins and rollbacks")
    history.add_argument("--kind", help="only this policy kind")
    history.add_argument("--limit", type=int, default=50)
    history.add_argument("--database-url", help="default: the server's database")
    history.add_argument("--json", action="store_true", help="print the events as JSON")
    history.set_defaults(func=_history)
