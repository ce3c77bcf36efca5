"""`tandem bench rest` on a small index: it fills the database, starts a real server, times
every query and reports each one's percentiles (the figures themselves: docs/benchmarks.md)."""

from __future__ import annotations

from sqlalchemy import func, select

from server.bench.rest import fill, run
from storage.db import Database, EpisodeFilter, EpisodeTag, count_episodes


def test_fill_writes_what_it_says(tmp_path) -> None:  # type: ignore[no-untyped-def]
    url = f"sqlite:///{tmp_path / 'b.db'}"
    filled = fill(url, 300)
    assert filled == {"episodes": 300, "sessions": 12, "segments": 900}
    with Database.open(url) as db, db.read() as tx:
        excluded = tx.scalar(select(func.count()).where(EpisodeTag.tag == "exclude"))
        assert count_episodes(tx, EpisodeFilter(excluded="include")) == 300  # type: ignore[arg-type]
        assert count_episodes(tx, EpisodeFilter()) == 300 - int(excluded or 0)


def test_every_query_is_timed_through_a_real_server() -> None:
    report = run(None, 500, 3)
    assert report["backend"] == "sqlite" and report["episodes"] == 500
    assert len(report["results"]) == 7
    for row in report["results"].values():
        assert 0 < row["p50_ms"] <= row["p95_ms"] <= row["max_ms"]
