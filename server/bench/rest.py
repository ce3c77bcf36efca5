"""``tandem bench rest``: REST latency of the episode list and the statistics over a big index.

Fills a fresh database (SQLite by default, or the empty database ``--database-url`` names,
e.g. PostgreSQL) with ``--episodes`` finished episodes as the journal would index them (20
operators, 3 tasks, 4 modes, 3 policy versions, 30 days, 3 control segments each, a tenth
tagged, a fiftieth excluded, a tenth flagged; PostgreSQL is then ANALYZEd, as autovacuum would
within a minute), starts a real ``tandem serve`` on it and times
``--requests`` sequential calls of each query over HTTP with the server's admin key: the
default list page of 100, a filtered page, a page 50 cursors deep, and the statistics by task,
day and policy version. Prints p50, p95 and max per query in milliseconds; exits 1 when a p95
is over ``--target-ms`` (the issue's 50 ms).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

DEFAULT_EPISODES = 10_000
DEFAULT_REQUESTS = 200
TARGET_MS = 50.0
TASKS = ("pick_place", "stack", "insertion")
MODES = ("teleop", "assist-manual", "assist-neural", "autonomy")
FLAGS = ("motionless", "jerky", "input_gap", "loop_overrun")
T0 = datetime(2026, 11, 1, tzinfo=UTC)


def fill(url: str, episodes: int) -> dict[str, Any]:
    """The index of ``episodes`` episodes at ``url`` (migrated here), bulk-inserted."""
    import random

    from sqlalchemy import insert

    from storage.db import (
        CollectionSession,
        ControlSegment,
        Database,
        EpisodeQualityFlag,
        EpisodeRow,
        EpisodeTag,
        Operator,
        PolicyVersion,
        upgrade_database,
    )
    from storage.db.ids import new_id

    upgrade_database(url)
    rng = random.Random(0)
    operators = [{"id": new_id(), "name": f"operator-{i:02d}", "created_at": T0}
                 for i in range(20)]
    versions: list[dict[str, Any]] = [
        {"id": new_id(), "kind": "grasp", "version": v, "checkpoint_key": f"g{v}.pt",
         "metrics": {}, "created_at": T0} for v in (1, 2, 3)]
    sessions: list[dict[str, Any]] = []
    rows: list[dict[str, Any]] = []
    segments: list[dict[str, Any]] = []
    tags: list[dict[str, Any]] = []
    flags: list[dict[str, Any]] = []
    per_session = 25
    for s in range(max(1, episodes // per_session)):
        sid, task, mode = new_id(), TASKS[s % 3], MODES[s % 4]
        start = T0 + timedelta(days=s % 30, minutes=s)
        sessions.append({"id": sid, "operator_id": operators[s % 20]["id"], "task": task,
                         "robot": "xarm7_ability", "mode": mode, "seed": s, "status": "ended",
                         "config": {}, "created_at": start})
        for i in range(per_session):
            if len(rows) == episodes:
                break
            eid, steps = new_id(), rng.randint(200, 900)
            begun = start + timedelta(seconds=40 * i)
            rows.append({"id": eid, "session_id": sid, "index_in_session": i, "task": task,
                         "robot": "xarm7_ability", "mode": mode, "seed": s * 100 + i,
                         "reset_options": {}, "step_count": steps, "control_hz": 30.0,
                         "status": "succeeded" if rng.random() < 0.6 else "failed",
                         "sim_duration_s": steps / 30, "started_at": begun,
                         "ended_at": begun + timedelta(seconds=steps / 30), "extra": {},
                         "recording_key": f"recordings/{sid}/{i}.mcap"})
            cut1, cut2 = steps // 3, 2 * steps // 3
            version = versions[(s + i) % 3]["id"]
            for ordinal, (source, trigger, begin, end, pv) in enumerate((
                    ("human", "manual", 0, cut1, None),
                    ("policy:grasp", "switcher", cut1, cut2, version),
                    ("human", "takeover:motion", cut2, steps, None))):
                segments.append({"id": new_id(), "episode_id": eid, "ordinal": ordinal,
                                 "source": source, "arm_source": source, "hand_source": source,
                                 "trigger": trigger, "start_step": begin, "end_step": end,
                                 "started_at": begun, "ended_at": begun,
                                 "policy_version_id": pv})
            if rng.random() < 0.1:
                tags.append({"episode_id": eid, "tag": "wobbly", "created_at": begun})
            if rng.random() < 0.02:
                tags.append({"episode_id": eid, "tag": "exclude", "created_at": begun})
            if rng.random() < 0.1:
                flags.append({"episode_id": eid, "flag": rng.choice(FLAGS), "occurrences": 1,
                              "steps": 30, "first_step": 10, "worst": 1.0})
    with Database.open(url) as db, db.transaction() as tx:
        for model, values in ((Operator, operators), (PolicyVersion, versions),
                              (CollectionSession, sessions), (EpisodeRow, rows),
                              (ControlSegment, segments), (EpisodeTag, tags),
                              (EpisodeQualityFlag, flags)):
            for chunk in range(0, len(values), 2000):
                tx.execute(insert(model), values[chunk:chunk + 2000])
    if url.startswith("postgresql"):
        # What autovacuum does within a minute of a bulk load: without statistics the planner
        # takes 10 000 rows for a handful and the first minute's plans are nested loops.
        from sqlalchemy import create_engine, text

        engine = create_engine(url, isolation_level="AUTOCOMMIT")
        with engine.connect() as connection:
            connection.execute(text("ANALYZE"))
        engine.dispose()
    return {"episodes": len(rows), "sessions": len(sessions), "segments": len(segments)}


def _timed(client: Any, path: str, params: dict[str, Any], requests: int) -> dict[str, float]:
    for _ in range(5):  # warm the server's caches and the database's
        client.get(path, params=params).raise_for_status()
    times = []
    for _ in range(requests):
        began = time.perf_counter()
        response = client.get(path, params=params)
        times.append((time.perf_counter() - began) * 1000)
        response.raise_for_status()
    times.sort()
    return {"p50_ms": statistics.median(times), "p95_ms": times[int(0.95 * (len(times) - 1))],
            "max_ms": times[-1]}


def _deep_cursor(client: Any, pages: int) -> str:
    cursor = None
    for _ in range(pages):
        params = {"limit": 100, **({"cursor": cursor} if cursor else {})}
        cursor = client.get("/api/v1/episodes", params=params).json()["next_cursor"]
    assert cursor is not None, "fewer episodes than the cursor depth"
    return str(cursor)


def run(url: str | None, episodes: int, requests: int) -> dict[str, Any]:
    import httpx

    from server.launcher import ServerProcess

    with tempfile.TemporaryDirectory(prefix="tandem-bench-rest-") as workdir:
        data_dir = Path(workdir)
        url = url or f"sqlite:///{data_dir / 'tandem.db'}"
        began = time.perf_counter()
        filled = fill(url, episodes)
        fill_s = time.perf_counter() - began
        server = ServerProcess(data_dir, {"TANDEM_DATABASE_URL": url})
        with server.running(), httpx.Client(base_url=server.base_url, timeout=60,
                                            trust_env=False,
                                            headers=server.auth_headers) as client:
            deep = _deep_cursor(client, min(50, episodes // 100 - 1))
            queries: dict[str, tuple[str, dict[str, Any]]] = {
                "list page of 100": ("/api/v1/episodes", {"limit": 100}),
                "list, filtered (operator, task, status, tag)": (
                    "/api/v1/episodes", {"limit": 100, "operator": "operator-03",
                                         "task": "stack", "status": "succeeded",
                                         "tags": "wobbly"}),
                "list, human share >= 0.5": ("/api/v1/episodes", {"limit": 100,
                                                                  "min_human_share": 0.5}),
                "list, a page 50 cursors deep": ("/api/v1/episodes", {"limit": 100,
                                                                      "cursor": deep}),
                "stats by task": ("/api/v1/stats", {"group_by": "task"}),
                "stats by day": ("/api/v1/stats", {"group_by": "day"}),
                "stats by policy version": ("/api/v1/stats", {"group_by": "policy_version"}),
            }
            results = {name: _timed(client, path, params, requests)
                       for name, (path, params) in queries.items()}
    backend = url.split(":", 1)[0].split("+", 1)[0]
    return {"backend": backend, "fill_s": fill_s, "requests": requests, **filled,
            "results": results}


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def register_subcommand(subparsers: Any) -> None:
    """Add ``tandem bench rest``."""
    parser = subparsers.add_parser(
        "rest", help="p95 of the episode list and the statistics over a big index",
        description=__doc__.split("\n\n", 1)[1] if __doc__ else None)
    parser.add_argument("--database-url", help="an EMPTY database to fill (default: a "
                                               "temporary SQLite file)")
    parser.add_argument("--episodes", type=_positive_int, default=DEFAULT_EPISODES)
    parser.add_argument("--requests", type=_positive_int, default=DEFAULT_REQUESTS,
                        help="timed requests per query")
    parser.add_argument("--target-ms", type=float, default=TARGET_MS)
    parser.add_argument("--json", action="store_true", help="print JSON instead of a table")
    parser.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    report = run(args.database_url, args.episodes, args.requests)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(f"{report['backend']}: {report['episodes']} episodes, {report['segments']} "
              f"segments (filled in {report['fill_s']:.1f} s); {report['requests']} requests "
              "each")
        print(f"{'query':48} {'p50 ms':>8} {'p95 ms':>8} {'max ms':>8}")
        for name, row in report["results"].items():
            print(f"{name:48} {row['p50_ms']:8.1f} {row['p95_ms']:8.1f} {row['max_ms']:8.1f}")
    slow = [name for name, row in report["results"].items() if row["p95_ms"] > args.target_ms]
    if slow:
        print(f"over {args.target_ms:g} ms p95: {', '.join(slow)}", file=sys.stderr)
        return 1
    return 0
