"""`tandem datasets freeze|list|show`: dataset versions, the data a retraining learns from.

``freeze`` selects episodes from the server's index (``--task``, ``--robot``, ``--modes``,
``--operators``, ``--since`` / ``--until``, ``--outcomes`` counted whole, ``--correction-outcomes``
whose corrective segments count; ``--where field=value`` passes any other `EpisodeFilter` field,
e.g. a review state), reads each recording once, and stores the version with its content hash
(`storage.dataset_versions`). Freezing the same data again names the version already frozen.
``list`` shows the versions, newest first; ``show NAME|ID|HASH-PREFIX`` one of them, with its
episodes. ``--json`` prints the result as JSON (progress on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from datetime import datetime
from typing import Any


def _csv(text: str) -> tuple[str, ...]:
    return tuple(part.strip() for part in text.split(",") if part.strip())


def _when(text: str) -> datetime:
    value = text.strip()
    try:
        moment = datetime.fromisoformat(value[:-1] + "+00:00" if value.endswith("Z") else value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"an ISO 8601 time with a zone, not {text!r}") from None
    if moment.tzinfo is None:
        raise argparse.ArgumentTypeError(f"give {text!r} a zone (e.g. +00:00 or Z)")
    return moment


def _pair(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--where takes field=value, not {text!r}")
    return name.strip(), value.strip()


def _store_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--database-url", help="default: the server's database")
    parser.add_argument("--object-store-url", help="default: the server's object store")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("datasets", help="dataset versions for retraining: freeze, "
                                                    "list, show")
    which = parser.add_subparsers(dest="datasets_command", metavar="SUBCOMMAND", required=True)

    freeze = which.add_parser("freeze", help="freeze a version from the index: successful "
                                             "episodes whole, corrections with their "
                                             "pre-intervention windows")
    freeze.add_argument("--task", default="pick_place")
    freeze.add_argument("--robot", default="xarm7_ability")
    freeze.add_argument("--name", help="default: <task>-<hash prefix>")
    freeze.add_argument("--description")
    freeze.add_argument("--modes", type=_csv, default=(), help="comma-separated (default all)")
    freeze.add_argument("--operators", type=_csv, default=(),
                        help="comma-separated operator names (default everyone's)")
    freeze.add_argument("--since", type=_when, help="episodes started at or after (ISO 8601)")
    freeze.add_argument("--until", type=_when, help="episodes started before (ISO 8601)")
    freeze.add_argument("--outcomes", type=_csv, default=("succeeded",),
                        help="outcomes whose episodes count whole (default succeeded)")
    freeze.add_argument("--correction-outcomes", type=_csv,
                        default=("failed", "aborted", "interrupted"),
                        help="outcomes whose corrective segments count (default failed, "
                             "aborted, interrupted; '' for none)")
    freeze.add_argument("--where", type=_pair, action="append", default=[], metavar="FIELD=VALUE",
                        help="another episode filter field (repeatable), e.g. a review state")
    freeze.add_argument("--json", action="store_true")
    _store_arguments(freeze)
    freeze.set_defaults(func=_freeze)

    listing = which.add_parser("list", help="dataset versions, newest first")
    listing.add_argument("--task")
    listing.add_argument("--json", action="store_true")
    _store_arguments(listing)
    listing.set_defaults(func=_list)

    show = which.add_parser("show", help="one version: its filter, counts and episodes")
    show.add_argument("dataset", help="name, id or content-hash prefix (6+ characters)")
    show.add_argument("--json", action="store_true")
    _store_arguments(show)
    show.set_defaults(func=_show)


def _progress(args: argparse.Namespace) -> Any:
    stream = sys.stderr if args.json else sys.stdout
    return lambda message: print(f"[datasets] {message}", file=stream, flush=True)


def _freeze(args: argparse.Namespace) -> int:
    from server.policies.storage_access import open_server_storage
    from storage.dataset_versions import DatasetSpec, freeze_dataset
    from storage.errors import StorageError

    try:
        spec = DatasetSpec(task=args.task, robot=args.robot, modes=args.modes,
                           operators=args.operators, started_after=args.since,
                           started_before=args.until, outcomes=args.outcomes,
                           correction_outcomes=args.correction_outcomes, where=dict(args.where))
        database, store = open_server_storage(args.database_url, args.object_store_url)
        try:
            result = freeze_dataset(database, store, spec, args.name, args.description,
                                    _progress(args))
        finally:
            database.close()
    except StorageError as exc:
        print(f"tandem datasets freeze: {exc}", file=sys.stderr)
        return 1
    summary = {**dataset_summary(result.dataset), "created": result.created,
               "candidates": result.candidates, "skipped": result.skipped}
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    said = "frozen" if result.created else "unchanged, this data is already frozen as"
    print(f"\n{said} dataset {summary['name']} ({summary['content_hash'][:12]}): "
          f"{summary['episodes']} episodes ({_reasons(summary)}) of {result.candidates} "
          f"candidates, {summary['steps']} steps")
    _print_counts(summary)
    if result.skipped:
        print("left out: " + ", ".join(f"{n} ({why})" for why, n in result.skipped.items()))
    return 0


def _list(args: argparse.Namespace) -> int:
    from server.policies.storage_access import open_server_storage
    from storage.db.datasets import list_dataset_versions

    database, _ = open_server_storage(args.database_url, args.object_store_url)
    try:
        with database.read() as tx:
            rows = [dataset_summary(d) for d in list_dataset_versions(tx, task=args.task)]
    finally:
        database.close()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    if not rows:
        print("no dataset versions; freeze one with `tandem datasets freeze --task TASK`")
        return 0
    print(f"{'name':<28}{'hash':<14}{'task':<12}{'episodes':>9}{'steps':>8}{'correction':>11}"
          f"  created")
    for row in rows:
        print(f"{row['name']:<28}{row['content_hash'][:12]:<14}{row['task']:<12}"
              f"{row['episodes']:>9}{row['steps']:>8}"
              f"{row['steps_by_source'].get('human:correction', 0):>11}  {row['created_at']}")
    print(f"({len(rows)} versions)")
    return 0


def _show(args: argparse.Namespace) -> int:
    from server.policies.storage_access import open_server_storage
    from storage.db.datasets import resolve_dataset
    from storage.errors import StorageError

    database, _ = open_server_storage(args.database_url, args.object_store_url)
    try:
        with database.read() as tx:
            dataset = resolve_dataset(tx, args.dataset)
            summary = dataset_summary(dataset)
            episodes = (dataset.manifest or {}).get("episodes", [])
    except StorageError as exc:
        print(f"tandem datasets show: {exc}", file=sys.stderr)
        return 1
    finally:
        database.close()
    if args.json:
        print(json.dumps({**summary, "episodes_detail": episodes}, indent=2))
        return 0
    print(f"dataset {summary['name']} ({summary['id']})\nhash {summary['content_hash']}\n"
          f"task {summary['task']} on {summary['robot']}, created {summary['created_at']}\n"
          f"filter {json.dumps(summary['filter'])}")
    print(f"{summary['episodes']} episodes ({_reasons(summary)}), {summary['steps']} steps")
    _print_counts(summary)
    for entry in episodes:
        ranges = ", ".join(f"{a}-{b}" for a, b in entry["ranges"])
        counts = ", ".join(f"{k} {v}" for k, v in entry["steps_by_source"].items())
        print(f"  {entry['episode_id']}  {entry['reason']:<10} steps {ranges:<16} {counts}")
    return 0


def dataset_summary(dataset: Any) -> dict[str, Any]:
    """A version's row as JSON (no per-episode detail)."""
    totals = (dataset.manifest or {}).get("totals", {})
    return {"id": str(dataset.id), "name": dataset.name,
            "content_hash": dataset.content_hash or "", "task": dataset.task,
            "robot": dataset.robot, "episodes": dataset.episode_count or 0,
            "steps": dataset.step_count or 0, "steps_by_source": dataset.steps_by_source or {},
            "pre_intervention_steps": totals.get("pre_intervention_steps", 0),
            "by_reason": totals.get("by_reason", {}), "filter": dataset.filter,
            "description": dataset.description, "created_at": dataset.created_at.isoformat()}


def _reasons(summary: dict[str, Any]) -> str:
    reasons = summary["by_reason"]
    return (f"{reasons.get('episode', 0)} whole, {reasons.get('correction', 0)} for their "
            "corrections")


def _print_counts(summary: dict[str, Any]) -> None:
    counts = summary["steps_by_source"]
    if counts:
        print("steps by source: " + ", ".join(f"{k} {v}" for k, v in counts.items())
              + f"; pre-intervention {summary['pre_intervention_steps']} (of policy:task)")
