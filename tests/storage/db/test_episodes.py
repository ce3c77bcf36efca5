import uuid

import pytest

from storage.db import (
    ControlSource,
    Database,
    EpisodeFilter,
    EpisodeStatus,
    SessionStatus,
    append_control_segment,
    count_episodes,
    create_episode,
    create_operator,
    finish_episode,
    get_episode,
    get_session,
    list_control_segments,
    list_episodes,
    mark_episode_interrupted,
    mark_unfinished_interrupted,
    set_session_status,
)
from storage.errors import InvalidStateError, InvalidValueError, NotFoundError
from tests.storage.db.helpers import at, new_episode, new_session


def test_episodes_copy_the_session_and_count_up(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx, task="stack", robot="panda", mode="assisted")
        first = new_episode(tx, session, seed=11, reset_options={"obj": "cube"}, control_hz=20)
        second = new_episode(tx, session, recording_key="recordings/x.mcap")
    assert (first.index_in_session, second.index_in_session) == (0, 1)
    assert (first.task, first.robot, first.mode) == ("stack", "panda", "assisted")
    assert first.status is EpisodeStatus.RUNNING and first.step_count == 0
    assert (first.seed, first.reset_options, first.control_hz) == (11, {"obj": "cube"}, 20.0)
    assert second.recording_key == "recordings/x.mcap"


def test_create_episode_refuses_bad_input(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        with pytest.raises(NotFoundError):
            create_episode(tx, uuid.uuid4())
        with pytest.raises(InvalidValueError, match="control_hz"):
            new_episode(tx, session, control_hz=0)
        with pytest.raises(InvalidValueError, match="reset_options"):
            new_episode(tx, session, reset_options=["x"])
        set_session_status(tx, session.id, "ended")
        with pytest.raises(InvalidStateError, match="no new episodes"):
            new_episode(tx, session)


def test_finish_episode_records_outcome_and_closes_the_last_segment(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(0))
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0)
        append_control_segment(
            tx,
            episode.id,
            source="policy:grasp",
            trigger="switcher",
            start_step=40,
            start_sim_time=2.0,
        )
        finished = finish_episode(
            tx,
            episode.id,
            status="failed",
            step_count=95,
            ended_at=at(5),
            sim_duration_s=4.75,
            failure_reason="object_dropped",
            recording_key="r/e.mcap",
        )
    assert finished.status is EpisodeStatus.FAILED
    assert (finished.step_count, finished.sim_duration_s) == (95, 4.75)
    assert (finished.ended_at, finished.failure_reason) == (at(5), "object_dropped")
    assert finished.recording_key == "r/e.mcap"
    with database.read() as tx:
        segments = list_control_segments(tx, episode.id)
    assert [(s.start_step, s.end_step) for s in segments] == [(0, 40), (40, 95)]
    assert segments[-1].end_sim_time == 4.75 and segments[-1].ended_at == at(5)


def test_finish_episode_checks_state_and_values(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(10))
        with pytest.raises(InvalidValueError, match="mark_episode_interrupted"):
            finish_episode(tx, episode.id, status="interrupted", step_count=1)
        with pytest.raises(InvalidValueError, match="episode status"):
            finish_episode(tx, episode.id, status="won", step_count=1)
        with pytest.raises(InvalidValueError, match="step_count"):
            finish_episode(tx, episode.id, status="succeeded", step_count=-1)
        with pytest.raises(InvalidValueError, match="before the episode started"):
            finish_episode(tx, episode.id, status="succeeded", step_count=1, ended_at=at(9))
        finish_episode(
            tx, episode.id, status=EpisodeStatus.SUCCEEDED, step_count=3, ended_at=at(11)
        )
        with pytest.raises(InvalidStateError, match="already succeeded"):
            finish_episode(tx, episode.id, status="aborted", step_count=3)
        with pytest.raises(InvalidStateError, match="already finished"):
            mark_episode_interrupted(tx, episode.id, step_count=3)


def test_mark_interrupted_is_idempotent_for_recovery(database: Database) -> None:
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(0))
        append_control_segment(tx, episode.id, source="human", trigger="manual", start_step=0)
        first = mark_episode_interrupted(
            tx,
            episode.id,
            step_count=57,
            reason="worker killed",
            recording_key="r/recovered.mcap",
            ended_at=at(3),
        )
    assert (first.status, first.step_count, first.ended_at) == (
        EpisodeStatus.INTERRUPTED,
        57,
        at(3),
    )
    with database.transaction() as tx:
        again = mark_episode_interrupted(tx, episode.id, step_count=58)
        segments = list_control_segments(tx, episode.id)
    assert (again.step_count, again.ended_at, again.failure_reason) == (58, at(3), "worker killed")
    assert again.recording_key == "r/recovered.mcap"
    assert [(s.start_step, s.end_step) for s in segments] == [(0, 57)]


def test_sweep_interrupts_every_running_episode_and_live_session(database: Database) -> None:
    with database.transaction() as tx:
        live = new_session(tx)
        set_session_status(tx, live.id, "running")
        running = new_episode(tx, live, started_at=at(0))
        done = new_episode(tx, live, started_at=at(0))
        finish_episode(tx, done.id, status="succeeded", step_count=5, ended_at=at(1))
        closed = new_session(tx)
        set_session_status(tx, closed.id, "ended")
        swept = mark_unfinished_interrupted(tx, reason="server restarted", at=at(9))
    assert [e.id for e in swept.episodes] == [running.id]
    assert [s.id for s in swept.sessions] == [live.id]
    with database.read() as tx:
        assert get_episode(tx, running.id).status is EpisodeStatus.INTERRUPTED
        assert get_episode(tx, running.id).failure_reason == "server restarted"
        assert get_episode(tx, done.id).status is EpisodeStatus.SUCCEEDED
        assert get_session(tx, live.id).status is SessionStatus.INTERRUPTED
        assert get_session(tx, closed.id).status is SessionStatus.ENDED
    with database.transaction() as tx:  # nothing left to sweep
        again = mark_unfinished_interrupted(tx, reason="again")
    assert (again.episodes, again.sessions) == ([], [])


def _seed_episodes(database: Database) -> dict[str, uuid.UUID]:
    """Six episodes over three sessions, two operators, with different sources and outcomes."""
    ids: dict[str, uuid.UUID] = {}
    with database.transaction() as tx:
        alice, bob = create_operator(tx, "alice"), create_operator(tx, "bob")
        s_alice = new_session(tx, operator_id=alice.id)
        s_bob = new_session(tx, operator_id=bob.id, task="stack", mode="corrective")
        s_anon = new_session(tx, robot="panda")
        plan = [
            ("a0", s_alice, 0, "succeeded", 100, ["human"]),
            ("a1", s_alice, 10, "failed", 80, ["human", "policy:grasp"]),
            ("b0", s_bob, 20, "succeeded", 150, ["policy:task", "human:correction", "policy:task"]),
            ("b1", s_bob, 30, "aborted", 20, ["policy:task"]),
            ("n0", s_anon, 40, "succeeded", 60, ["human", "hold"]),
            ("n1", s_anon, 50, None, 0, ["human"]),  # still running
        ]
        for name, session, start, outcome, steps, sources in plan:
            episode = new_episode(tx, session, started_at=at(start))
            for n, source in enumerate(sources):
                append_control_segment(
                    tx, episode.id, source=source, trigger="manual", start_step=n * 10
                )
            if outcome is not None:
                finish_episode(
                    tx, episode.id, status=outcome, step_count=steps, ended_at=at(start + 5)
                )
            ids[name] = episode.id
    return ids


@pytest.mark.parametrize(
    ("criteria", "expected"),
    [
        (EpisodeFilter(), ["n1", "n0", "b1", "b0", "a1", "a0"]),
        (EpisodeFilter(task="stack"), ["b1", "b0"]),
        (EpisodeFilter(robot="panda"), ["n1", "n0"]),
        (EpisodeFilter(mode="corrective"), ["b1", "b0"]),
        (EpisodeFilter(operator="alice"), ["a1", "a0"]),
        (EpisodeFilter(status=("succeeded",)), ["n0", "b0", "a0"]),  # type: ignore[arg-type]
        (EpisodeFilter(status=("failed", "aborted")), ["b1", "a1"]),  # type: ignore[arg-type]
        (EpisodeFilter(control_source=ControlSource.HUMAN_CORRECTION), ["b0"]),
        (EpisodeFilter(control_source=ControlSource.HUMAN), ["n1", "n0", "a1", "a0"]),
        (EpisodeFilter(started_after=at(10), started_before=at(40)), ["b1", "b0", "a1"]),
        (EpisodeFilter(sort="started_at", limit=2), ["a0", "a1"]),
        (EpisodeFilter(sort="started_at", limit=2, offset=2), ["b0", "b1"]),
        (EpisodeFilter(sort="started_at", offset=5), ["n1"]),
        (EpisodeFilter(sort="-step_count"), ["b0", "a0", "a1", "n0", "b1", "n1"]),
        (EpisodeFilter(sort="ended_at"), ["a0", "a1", "b0", "b1", "n0", "n1"]),  # NULL last
        (EpisodeFilter(operator="alice", status=("succeeded",)), ["a0"]),  # type: ignore[arg-type]
    ],
)
def test_list_episodes_filters_sorts_and_pages(
    database: Database, criteria: EpisodeFilter, expected: list[str]
) -> None:
    ids = _seed_episodes(database)
    names = {value: key for key, value in ids.items()}
    with database.read() as tx:
        assert [names[e.id] for e in list_episodes(tx, criteria)] == expected
        assert count_episodes(tx, criteria) == len(list_episodes(tx, criteria.without_page()))


def test_list_episodes_by_session_and_operator_id(database: Database) -> None:
    ids = _seed_episodes(database)
    with database.read() as tx:
        b0 = get_episode(tx, ids["b0"])
        operator_id = get_session(tx, b0.session_id).operator_id
        by_session = list_episodes(tx, EpisodeFilter(session_id=b0.session_id, sort="started_at"))
        by_operator = list_episodes(tx, EpisodeFilter(operator_id=operator_id, sort="started_at"))
    assert [e.id for e in by_session] == [ids["b0"], ids["b1"]]
    assert [e.id for e in by_operator] == [ids["b0"], ids["b1"]]


def test_pages_cover_every_episode_exactly_once(database: Database) -> None:
    ids = _seed_episodes(database)
    seen: list[uuid.UUID] = []
    with database.read() as tx:
        for offset in range(0, 6, 4):
            page = list_episodes(tx, EpisodeFilter(sort="-step_count", limit=4, offset=offset))
            seen.extend(e.id for e in page)
    assert sorted(seen) == sorted(ids.values())


def test_interrupting_tolerates_a_clock_behind_the_episode_start(database: Database) -> None:
    # The worker that started the episode had a clock ahead of the recovering server's.
    with database.transaction() as tx:
        episode = new_episode(tx, new_session(tx), started_at=at(100))
        swept = mark_unfinished_interrupted(tx, reason="server restarted", at=at(50))
    assert [e.id for e in swept.episodes] == [episode.id]
    assert swept.episodes[0].ended_at == at(100)
