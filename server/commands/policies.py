"""`tandem policies list`: the registered policy versions, and which one new sessions run.

Per kind the latest registered version is what a new session runs; with none registered the
shipped checkpoint (``kind@shipped+<sha256[:8]>``) is. Reads the server's database (``TANDEM_*``
settings or ``--database-url``).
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

    database, _ = open_server_storage(database_url)
    try:
        with database.read() as tx:
            versions = list_policy_versions(tx, kind=kind)
            registered: list[dict[str, Any]] = [{
                "kind": v.kind, "label": v.label, "version": v.version,
                "checkpoint_key": v.checkpoint_key, "created_at": v.created_at.isoformat(),
                "parent": None, "parent_id": str(v.parent_id) if v.parent_id else None,
                "id": str(v.id), "metrics": v.metrics, "current": False,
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
        rows.append({"kind": name, "label": shipped_label(name, shipped), "version": 0,
                     "checkpoint_key": None, "path": str(shipped), "exists": shipped.is_file(),
                     "created_at": None, "parent": None, "metrics": {}, "current": not own})
        if own:
            own[-1]["current"] = True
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
        mark = "* " if row["current"] else "  "
        created = (row["created_at"] or "")[:19].replace("T", " ")
        where = row["checkpoint_key"] or (row["path"] if row["exists"] else "(no shipped file)")
        print(f"{mark}{row['label']:<20}{created:<22}{row['parent'] or '-':<14}{where:<42}"
              f"{_headline(row['kind'], row['metrics'])}")
    print("\n* = what a new session runs (the latest registered version, else the shipped file)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    """Add `tandem policies list`."""
    parser = subparsers.add_parser("policies", help="policy versions: list")
    which = parser.add_subparsers(dest="policies_command", metavar="SUBCOMMAND", required=True)
    listing = which.add_parser("list", help="registered versions and the shipped fallback")
    listing.add_argument("--kind", help="only this policy kind (grasp, switcher, ...)")
    listing.add_argument("--database-url", help="default: the server's database")
    listing.add_argument("--json", action="store_true", help="print the rows as JSON")
    listing.set_defaults(func=_list)
