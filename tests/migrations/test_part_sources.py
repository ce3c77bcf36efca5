"""Revision 0006: control segments gain `arm_source` and `hand_source`, backfilled from the
overall `source`, and `policy:hand` joins the sources; the downgrade takes the columns away and
refuses while a segment's overall source is the word the older schema lacks."""

from __future__ import annotations

import uuid

import pytest
from sqlalchemy import inspect

from storage.db import (
    Database,
    append_control_segment,
    downgrade_database,
    list_control_segments,
    upgrade_database,
)
from storage.db.engine import create_database_engine
from storage.db.vocabulary import ControlSource
from storage.errors import MigrationError
from tests.migrations.schema import checked_values, columns, execute

OLD = {"human", "policy:grasp", "policy:task", "human:correction", "hold"}


def _seed_at_0005(url: str) -> uuid.UUID:
    """A running episode with two segments as 0005 wrote them (one source for the whole robot;
    the last one still open)."""
    key = (lambda u: u.hex) if url.startswith("sqlite") else str
    session_id, episode_id = uuid.uuid4(), uuid.uuid4()
    execute(url, "INSERT INTO sessions (id, task, robot, mode, status, config, created_at) "
                  "VALUES (:id, 't', 'r', 'm', 'ended', '{}', '2026-01-01 00:00:00')",
             id=key(session_id))
    execute(url, "INSERT INTO episodes (id, session_id, index_in_session, task, robot, mode, "
                  "reset_options, status, step_count, started_at, extra) VALUES (:id, :session, "
                  "0, 't', 'r', 'm', '{}', 'running', 0, '2026-01-01 00:00:00', '{}')",
             id=key(episode_id), session=key(session_id))
    for ordinal, (source, start, end) in enumerate([("human", 0, 40), ("policy:grasp", 40, None)]):
        execute(url, "INSERT INTO control_segments (id, episode_id, ordinal, source, trigger, "
                      "start_step, end_step, started_at) VALUES (:id, :episode, :ordinal, "
                      ":source, 'manual', :start, :end, '2026-01-01 00:00:00')",
                 id=key(uuid.uuid4()), episode=key(episode_id), ordinal=ordinal, source=source,
                 start=start, end=end)
    return episode_id


def test_0006_backfills_the_part_sources_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0005")
    episode_id = _seed_at_0005(database_url)
    assert checked_values(database_url, "control_segments", "source") == OLD

    assert upgrade_database(database_url, "0006") == "0006"
    rows = execute(database_url, "SELECT source, arm_source, hand_source FROM "
                                  "control_segments ORDER BY ordinal")
    assert rows == [("human", "human", "human"), ("policy:grasp", "policy:grasp",
                                                  "policy:grasp")]
    new = OLD | {"policy:hand"}
    for column in ("source", "arm_source", "hand_source"):
        assert checked_values(database_url, "control_segments", column) == new, column
    described = {c["name"]: c for c in inspect(create_database_engine(database_url))
                 .get_columns("control_segments")}
    assert not described["arm_source"]["nullable"] and not described["hand_source"]["nullable"]
    # The repository functions read through today's models: give them today's schema (later
    # revisions add columns), then come back down through this revision's downgrade.
    upgrade_database(database_url)
    with Database.open(database_url) as db, db.transaction() as tx:
        # The copilot's split: the human's arm, the hand policy's hand, on the same steps.
        append_control_segment(tx, episode_id, source="human", trigger="manual",
                               start_step=50, arm_source="human", hand_source="policy:hand")
        segments = list_control_segments(tx, episode_id)
        assert (segments[-1].arm_source, segments[-1].hand_source) == (
            ControlSource.HUMAN, ControlSource.POLICY_HAND)
    with pytest.raises(Exception, match="CHECK|check"):
        execute(database_url, "UPDATE control_segments SET hand_source = 'policy:dance'")

    assert downgrade_database(database_url, "0005") == "0005"
    assert not {"arm_source", "hand_source"} & columns(database_url, "control_segments")
    assert checked_values(database_url, "control_segments", "source") == OLD
    assert [r[0] for r in execute(database_url, "SELECT source FROM control_segments "
                                                 "ORDER BY ordinal")] == [
        "human", "policy:grasp", "human"]
    # And up again: the segment the copilot split is one source's once more.
    assert upgrade_database(database_url) is not None
    assert execute(database_url, "SELECT arm_source, hand_source FROM control_segments "
                                  "WHERE ordinal = 2") == [("human", "human")]


def test_0006_downgrade_refuses_a_segment_whose_overall_source_is_the_hand_policy(
        database_url: str) -> None:
    upgrade_database(database_url, "0005")
    episode_id = _seed_at_0005(database_url)
    upgrade_database(database_url, "0006")
    # The repository functions read through today's models: give them today's schema (later
    # revisions add columns), then come back down through this revision's downgrade.
    upgrade_database(database_url)
    with Database.open(database_url) as db, db.transaction() as tx:
        append_control_segment(tx, episode_id, source="policy:hand", trigger="manual",
                               start_step=50)
    with pytest.raises(MigrationError, match="policy:hand"):
        downgrade_database(database_url, "0005")
    # nothing half-done
    assert {"arm_source", "hand_source"} <= columns(database_url, "control_segments")
