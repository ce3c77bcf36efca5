"""Control segments with per-part sources (both backends): a boundary wherever the overall
source, the trigger, the arm's or the hand's source changes; the control event names the parts
when they differ; the episode filter finds a part's source too."""

from __future__ import annotations

import pytest

from storage.db import (
    ControlSource,
    Database,
    EpisodeFilter,
    EventKind,
    append_control_segment,
    finish_episode,
    list_control_segments,
    list_episodes,
    list_events,
)
from storage.errors import InvalidValueError
from tests.storage.db.helpers import new_episode, new_session

H, P, HOLD = ControlSource.HUMAN, ControlSource.POLICY_HAND, ControlSource.HOLD


def test_a_part_change_alone_starts_a_segment(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx, mode="copilot"))
        append_control_segment(tx, episode.id, source="hold", trigger="failure:no_input",
                               start_step=0)
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=5)
        # The hand policy takes the hand: overall source and trigger stay, the segment does not.
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=25,
                               hand_source="policy:hand")
        append_control_segment(tx, episode.id, source="hold", trigger="failure:stale_input",
                               start_step=55, arm_source="hold", hand_source="policy:hand")
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=65)
        finish_episode(tx, episode.id, status="succeeded", step_count=80)
    with database.read() as tx:
        segments = [(s.source, s.arm_source, s.hand_source, s.start_step, s.end_step)
                    for s in list_control_segments(tx, episode.id)]
        payloads = [e.payload for e in list_events(tx, episode_id=episode.id,
                                                   kind=EventKind.CONTROL)]
    assert segments == [(HOLD, HOLD, HOLD, 0, 5), (H, H, H, 5, 25), (H, H, P, 25, 55),
                        (HOLD, HOLD, P, 55, 65), (H, H, H, 65, 80)]
    # The parts are in the event where they differ from the overall source, and only there.
    assert [(p.get("arm_source"), p.get("hand_source")) for p in payloads] == [
        (None, None), (None, None), ("human", "policy:hand"), ("hold", "policy:hand"),
        (None, None)]


def test_a_change_that_repeats_the_open_segment_continues_it(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0,
                               hand_source="policy:hand")
        # The arbiter changed state, but nobody else drives anything: one run in the file.
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=30,
                               arm_source="human", hand_source="policy:hand",
                               details={"state": "copilot:holding"})
        finish_episode(tx, episode.id, status="succeeded", step_count=50)
    with database.read() as tx:
        segments = list_control_segments(tx, episode.id)
        events = list_events(tx, episode_id=episode.id, kind=EventKind.CONTROL)
    assert [(s.start_step, s.end_step, s.hand_source) for s in segments] == [(0, 50, P)]
    assert [e.payload["segment"] for e in events] == [0, 0]  # the history keeps both changes
    assert events[1].payload["state"] == "copilot:holding"


def test_part_sources_are_validated(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        with pytest.raises(InvalidValueError, match="hand source"):
            append_control_segment(tx, episode.id, source="human", trigger="manual",
                                   start_step=0, hand_source="policy:dance")
        with pytest.raises(InvalidValueError, match="arm source"):
            append_control_segment(tx, episode.id, source="human", trigger="manual",
                                   start_step=0, arm_source="robot")


def test_the_control_source_filter_finds_a_part_source(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        teleop = new_episode(tx, session)
        append_control_segment(tx, teleop.id, source="human", trigger="manual", start_step=0)
        copilot = new_episode(tx, session)
        append_control_segment(tx, copilot.id, source="human", trigger="manual", start_step=0,
                               hand_source="policy:hand")
    with database.read() as tx:
        def found(source: ControlSource) -> set[object]:
            return {e.id for e in list_episodes(tx, EpisodeFilter(control_source=source))}

        assert found(P) == {copilot.id}
        assert found(H) == {teleop.id, copilot.id}
        assert found(HOLD) == set()
