"""Revision 0008 adds the review and quality tables and the listing indexes beside existing
episodes; its downgrade takes them away and leaves the episodes."""

from __future__ import annotations

from sqlalchemy import inspect

from storage.db import (
    Database,
    EpisodeFilter,
    create_episode,
    create_session,
    downgrade_database,
    list_episodes,
    set_review,
    upgrade_database,
)
from storage.db.engine import create_database_engine

REVIEW_TABLES = {"episode_tags", "episode_reviews", "episode_spans", "episode_quality",
                 "episode_quality_flags"}
INDEXES = {("episodes", "ix_episodes_mode"), ("episodes", "ix_episodes_ended_at"),
           ("sessions", "ix_sessions_mode"),
           ("control_segments", "ix_control_segments_episode_id_source")}


def _schema(url: str) -> tuple[set[str], set[tuple[str, str]]]:
    engine = create_database_engine(url)
    try:
        inspector = inspect(engine)
        tables = set(inspector.get_table_names())
        indexes = {(table, str(index["name"])) for table in ("episodes", "sessions",
                                                        "control_segments")
                   for index in inspector.get_indexes(table)}
        return tables, indexes
    finally:
        engine.dispose()


def test_0008_adds_review_beside_existing_episodes_and_back(database_url: str) -> None:
    upgrade_database(database_url)
    with Database.open(database_url) as db, db.transaction() as tx:
        session = create_session(tx, task="stack", robot="panda", mode="teleop")
        episode = create_episode(tx, session.id)
        set_review(tx, episode.id, tags=["exclude"], note="n", failure_reason=None, by="t")
    tables, indexes = _schema(database_url)
    assert REVIEW_TABLES <= tables and INDEXES <= indexes

    downgrade_database(database_url, "0007")
    tables, indexes = _schema(database_url)
    assert not REVIEW_TABLES & tables and not INDEXES & indexes
    assert "episodes" in tables

    upgrade_database(database_url)
    with Database.open(database_url) as db, db.read() as tx:
        # The tag went with its table: the episode is no longer excluded.
        assert [e.id for e in list_episodes(tx, EpisodeFilter())] == [episode.id]
