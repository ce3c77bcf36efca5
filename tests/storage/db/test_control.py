import pytest

from storage.db import (
    ControlSource,
    Database,
    EventKind,
    append_control_segment,
    append_event,
    current_control_segment,
    finish_episode,
    list_control_segments,
    list_events,
    register_policy_version,
)
from storage.errors import InvalidStateError, InvalidValueError
from tests.storage.db.helpers import at, new_episode, new_session


def test_segments_tile_the_episode_and_log_control_changes(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(0))
        grasp = register_policy_version(tx, kind="grasp", checkpoint_key="ckpt/grasp-1.pt")
        assert current_control_segment(tx, episode.id) is None
        append_control_segment(
            tx,
            episode.id,
            source="policy:task",
            trigger="manual",
            start_step=0,
            start_sim_time=0.0,
            started_at=at(0),
        )
        append_control_segment(
            tx,
            episode.id,
            source=ControlSource.HUMAN_CORRECTION,
            trigger="takeover:button",
            start_step=30,
            start_sim_time=1.5,
            started_at=at(2),
        )
        append_control_segment(
            tx,
            episode.id,
            source="policy:grasp",
            trigger="switcher",
            start_step=52,
            policy_version_id=grasp.id,
            started_at=at(3),
        )
        assert current_control_segment(tx, episode.id).start_step == 52  # type: ignore[union-attr]
        finish_episode(tx, episode.id, status="succeeded", step_count=80, ended_at=at(4))
    with database.read() as tx:
        segments = list_control_segments(tx, episode.id)
        changes = list_events(tx, episode_id=episode.id, kind=EventKind.CONTROL)
    assert [(s.ordinal, s.source, s.start_step, s.end_step) for s in segments] == [
        (0, ControlSource.POLICY_TASK, 0, 30),
        (1, ControlSource.HUMAN_CORRECTION, 30, 52),
        (2, ControlSource.POLICY_GRASP, 52, 80),
    ]
    assert segments[0].end_sim_time == 1.5 and segments[0].ended_at == at(2)
    assert segments[2].policy_version_id == grasp.id
    assert [e.payload for e in changes] == [
        {"source": "policy:task", "previous_source": None, "trigger": "manual", "segment": 0},
        {
            "source": "human:correction",
            "previous_source": "policy:task",
            "trigger": "takeover:button",
            "segment": 1,
        },
        {
            "source": "policy:grasp",
            "previous_source": "human:correction",
            "trigger": "switcher",
            "segment": 2,
        },
    ]
    assert [e.step for e in changes] == [0, 30, 52]


def test_control_change_details_sit_beside_the_core_fields(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0)
        append_control_segment(
            tx, episode.id, source="policy:grasp", trigger="switcher", start_step=40,
            details={"switch_threshold": 0.85, "state": "policy_grasp", "source": "forged",
                     "segment": 9},
        )
        with pytest.raises(InvalidValueError, match="details"):
            append_control_segment(tx, episode.id, source="human", trigger="manual",
                                   start_step=50, details={1: "not a str key"})  # type: ignore[dict-item]
    with database.read() as tx:
        changes = list_events(tx, episode_id=episode.id, kind="control_change")  # the old name
    assert changes[-1].payload == {
        "switch_threshold": 0.85, "state": "policy_grasp", "source": "policy:grasp",
        "previous_source": "human", "trigger": "switcher", "segment": 1,
    }
    assert len(changes) == 2  # the refused change left nothing behind
    with database.read() as tx:
        assert [s.start_step for s in list_control_segments(tx, episode.id)] == [0, 40]


def test_control_events_are_stored_under_the_wire_name(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0)
        # A writer that still says control_change (as recordings did) is stored under the
        # new name, so the index holds one name per kind.
        append_event(tx, kind="control_change", episode_id=episode.id, step=3)
    with database.read() as tx:
        stored = list_events(tx, episode_id=episode.id)
        found = list_events(tx, episode_id=episode.id, kind=EventKind.CONTROL)
    assert [e.kind for e in stored] == ["control", "control"] and len(found) == 2


def test_segment_input_is_validated(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx))
        append_control_segment(
            tx, episode.id, source="human", trigger="manual", start_step=10, record_event=False
        )
        with pytest.raises(InvalidValueError, match="control source"):
            append_control_segment(tx, episode.id, source="robot", trigger="manual", start_step=11)
        with pytest.raises(InvalidValueError, match="trigger"):
            append_control_segment(tx, episode.id, source="hold", trigger="because", start_step=11)
        with pytest.raises(InvalidValueError, match="before the open segment"):
            append_control_segment(tx, episode.id, source="hold", trigger="manual", start_step=9)
        with pytest.raises(InvalidValueError, match="start_step"):
            append_control_segment(tx, episode.id, source="hold", trigger="manual", start_step=-1)
        finish_episode(tx, episode.id, status="aborted", step_count=12)
        with pytest.raises(InvalidStateError, match="not running"):
            append_control_segment(tx, episode.id, source="hold", trigger="manual", start_step=12)
        assert list_events(tx, episode_id=episode.id) == []  # record_event=False


def test_events_belong_to_a_session_and_optionally_an_episode(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        episode = new_episode(tx, session)
        other = new_session(tx)
        append_event(tx, kind="operator_connected", session_id=session.id, occurred_at=at(0))
        failure = append_event(
            tx,
            kind="failure",
            episode_id=episode.id,
            step=120,
            sim_time=6.0,
            payload={"reason": "object_dropped", "height": 0.01},
            occurred_at=at(6),
        )
        append_event(
            tx,
            kind="takeover",
            episode_id=episode.id,
            step=121,
            occurred_at=at(7),
            payload={"by": "motion"},
        )
        append_event(tx, kind="operator_connected", session_id=other.id, occurred_at=at(1))
    assert failure.session_id == session.id
    with database.read() as tx:
        assert [e.kind for e in list_events(tx, session_id=session.id)] == [
            "operator_connected",
            "failure",
            "takeover",
        ]
        assert [e.step for e in list_events(tx, episode_id=episode.id)] == [120, 121]
        assert len(list_events(tx, kind="operator_connected")) == 2
        assert len(list_events(tx, session_id=session.id, limit=1)) == 1


def test_event_input_is_validated(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        episode = new_episode(tx, session)
        other = new_session(tx)
        with pytest.raises(InvalidValueError, match="reason"):
            append_event(tx, kind="failure", episode_id=episode.id, payload={})
        with pytest.raises(InvalidValueError, match="event kind"):
            append_event(tx, kind="Big Bang", session_id=session.id)
        with pytest.raises(InvalidValueError, match="episode_id or a session_id"):
            append_event(tx, kind="marker")
        with pytest.raises(InvalidValueError, match="not in session"):
            append_event(tx, kind="marker", episode_id=episode.id, session_id=other.id)
        with pytest.raises(InvalidValueError, match="finite"):
            append_event(tx, kind="marker", session_id=session.id, sim_time=float("nan"))
        with pytest.raises(InvalidValueError, match="payload"):
            append_event(tx, kind="marker", session_id=session.id, payload={1: "x"})  # type: ignore[dict-item]


def test_no_segment_is_ever_empty(database: Database) -> None:
    """The hold an episode starts in, left before its first step, is replaced, not kept as a
    zero-length segment; a change on the last tick leaves no empty segment at the end."""
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(0))
        append_control_segment(tx, episode.id, source="hold", trigger="failure:no_input",
                               start_step=0)
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0,
                               start_sim_time=0.0)
        append_control_segment(tx, episode.id, source="policy:grasp", trigger="switcher",
                               start_step=20, start_sim_time=1.0)
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=35,
                               start_sim_time=1.75)
        finish_episode(tx, episode.id, status="succeeded", step_count=35, ended_at=at(4))
    with database.read() as tx:
        segments = list_control_segments(tx, episode.id)
        changes = list_events(tx, episode_id=episode.id, kind=EventKind.CONTROL)
    assert [(s.ordinal, s.source, s.trigger, s.start_step, s.end_step, s.start_sim_time)
            for s in segments] == [
        (0, ControlSource.HUMAN, "manual", 0, 20, 0.0),
        (1, ControlSource.POLICY_GRASP, "switcher", 20, 35, 1.0),
    ]
    # The history of changes keeps every one, in order.
    assert [(e.payload["previous_source"], e.payload["source"]) for e in changes] == [
        (None, "hold"), ("hold", "human"), ("human", "policy:grasp"), ("policy:grasp", "human")]
