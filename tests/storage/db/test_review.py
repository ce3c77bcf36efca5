"""Episode review, quality flags and the filters and cursors over them, on a real index
(SQLite and PostgreSQL)."""

from __future__ import annotations

import uuid

import pytest

from storage.db import (
    Database,
    EpisodeFilter,
    Flag,
    add_span,
    append_control_segment,
    decode_cursor,
    delete_span,
    episode_flags,
    finish_episode,
    get_review,
    list_episodes,
    register_policy_version,
    save_quality,
    set_review,
)
from storage.db.episodes import episode_cursor
from storage.errors import InvalidFilterError, InvalidValueError, NotFoundError
from tests.storage.db.helpers import at, new_episode, new_session


def _three(db: Database) -> list[str]:
    """Three finished episodes: human only (10 steps), grasp policy then a human take-over
    (4 + 6 steps, policy grasp@1), and policy only (10 steps)."""
    with db.transaction() as tx:
        session = new_session(tx)
        grasp = register_policy_version(tx, kind="grasp", checkpoint_key="g.pt")
        ids = []
        for index, plan in enumerate((
                [("human", "manual", 0)],
                [("policy:grasp", "switcher", 0), ("human", "takeover:motion", 4)],
                [("policy:grasp", "manual", 0)])):
            episode = new_episode(tx, session, started_at=at(index))
            for source, trigger, start in plan:
                append_control_segment(tx, episode.id, source=source, trigger=trigger,
                                       start_step=start,
                                       policy_version_id=grasp.id if source != "human" else None)
            finish_episode(tx, episode.id, status="succeeded", step_count=10, ended_at=at(50))
            ids.append(str(episode.id))
        return ids


def _ids(db: Database, **criteria: object) -> list[str]:
    with db.read() as tx:
        return [str(e.id) for e in list_episodes(tx, EpisodeFilter.from_mapping(
            {"sort": "started_at", **criteria}))]


def test_tags_note_reason_and_spans_round_trip(database: Database) -> None:
    first, _, _ = _three(database)
    with database.transaction() as tx:
        review = set_review(tx, first, tags=["wobbly", "exclude", "wobbly"], note="slipped",
                            failure_reason="grasp_slip", by="trent")
        add_span(tx, first, start_step=2, end_step=5, label="slip", note="here", by="trent")
    assert review.tags == ["exclude", "wobbly"]
    with database.read() as tx:
        again = get_review(tx, first)
    assert (again.note, again.failure_reason, again.updated_by) == ("slipped", "grasp_slip",
                                                                    "trent")
    assert [(s.start_step, s.end_step, s.label) for s in again.spans] == [(2, 5, "slip")]
    with database.transaction() as tx:  # a review replaces: the tags given are the tags
        delete_span(tx, first, again.spans[0].id)
        review = set_review(tx, first, tags=["ok"], note=" ", failure_reason=None, by="ada")
    assert (review.tags, review.note, review.failure_reason, review.spans) == (["ok"], None,
                                                                               None, [])


@pytest.mark.parametrize(("tags", "span", "message"), [
    (["Has Space"], None, "is not a tag"),
    (["ok"], (5, 5, "x"), "must be after"),
    (["ok"], (0, 11, "x"), "beyond the episode's 10 steps"),
    (["ok"], (0, 1, "NOT A TAG"), "is not a tag"),
])
def test_bad_reviews_are_refused(database: Database, tags: list[str],
                                 span: tuple[int, int, str] | None, message: str) -> None:
    first, _, _ = _three(database)
    with database.transaction() as tx, pytest.raises(InvalidValueError, match=message):
        set_review(tx, first, tags=tags, note=None, failure_reason=None, by=None)
        if span is not None:
            add_span(tx, first, start_step=span[0], end_step=span[1], label=span[2])


def test_an_excluded_episode_is_left_out_by_default(database: Database) -> None:
    first, second, third = _three(database)
    with database.transaction() as tx:
        set_review(tx, first, tags=["exclude"], note=None, failure_reason=None, by="trent")
        set_review(tx, second, tags=["wobbly"], note=None, failure_reason="slip", by="trent")
    assert _ids(database) == [second, third]  # the default every selection starts from
    assert _ids(database, excluded="include") == [first, second, third]
    assert _ids(database, excluded="only") == [first]
    assert _ids(database, tags="wobbly") == [second]
    assert _ids(database, failure_reason="slip") == [second]
    assert _ids(database, tags="exclude", excluded="include") == [first]


def test_control_filters(database: Database) -> None:
    first, second, third = _three(database)
    assert _ids(database, policy_version="grasp@1") == [second, third]
    assert _ids(database, policy_version="grasp@2") == []
    assert _ids(database, min_interventions="1") == [second]
    assert _ids(database, max_interventions="0") == [first, third]
    assert _ids(database, min_human_share="0.5") == [first, second]
    assert _ids(database, min_human_share="0.7") == [first]
    assert _ids(database, max_human_share="0") == [third]


def test_quality_flags_are_stored_replaced_and_filtered(database: Database) -> None:
    first, second, _ = _three(database)
    with database.transaction() as tx:
        save_quality(tx, first, flags=[Flag("motionless", 1, 40, 3, 2.5)], stats={"a": 1},
                     thresholds={"motionless_s": 2.0})
        save_quality(tx, second, flags=[Flag("jerky", 2, 2, 7, 0.9),
                                        Flag("motionless", 1, 30, 0, 2.1)], stats={},
                     thresholds={})
        save_quality(tx, first, flags=[], stats={}, thresholds={})  # recomputed: none now
    assert _ids(database, quality_flags="motionless") == [second]
    assert _ids(database, quality_flags="motionless,jerky") == [second]
    with database.read() as tx:
        assert episode_flags(tx, [uuid.UUID(first), uuid.UUID(second)]) == {
            uuid.UUID(second): ["jerky", "motionless"]}
    with pytest.raises(InvalidFilterError, match="quality_flags must be of"):
        EpisodeFilter(quality_flags=("sleepy",))


@pytest.mark.parametrize("sort", ["started_at", "-started_at", "-ended_at", "task"])
def test_cursor_pages_cover_every_row_once(database: Database, sort: str) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        for index in range(7):  # ties on ended_at and task; one ended_at NULL
            episode = new_episode(tx, session, started_at=at(index))
            if index != 3:
                finish_episode(tx, episode.id, status="failed", step_count=1,
                               ended_at=at(100 + index // 3))
    criteria = EpisodeFilter(sort=sort, limit=3, excluded="include")  # type: ignore[arg-type]
    with database.read() as tx:
        everything = [e.id for e in list_episodes(tx, EpisodeFilter(sort=sort, limit=None))]
        seen, cursor = [], None
        while True:
            page = list_episodes(tx, criteria, cursor=cursor)
            seen += [e.id for e in page]
            if len(page) < 3:
                break
            cursor = decode_cursor(episode_cursor(page[-1], sort), sort)
    assert seen == everything and len(everything) == 7


def test_a_cursor_of_another_order_or_made_up_is_refused() -> None:
    with pytest.raises(InvalidFilterError, match="made for sort"):
        decode_cursor("eyJzb3J0IjoidGFzayIsInZhbHVlIjoieCIsImlkIjoiMDAwMDAwMDAtMDAwMC00MDAwLTgw"
                      "MDAtMDAwMDAwMDAwMDAwIn0", "-started_at")
    with pytest.raises(InvalidFilterError, match="not a cursor"):
        decode_cursor("!!!", "-started_at")


def test_a_review_of_no_episode_is_not_found(database: Database) -> None:
    with database.transaction() as tx, pytest.raises(NotFoundError):
        set_review(tx, "00000000-0000-4000-8000-000000000000", tags=[], note=None,
                   failure_reason=None, by=None)


def test_statistics_by_policy_version_operator_and_day(database: Database) -> None:
    from storage.db.stats import episode_stats

    first, second, third = _three(database)
    with database.read() as tx:
        by_version = {g.key: g for g in episode_stats(tx, EpisodeFilter(), "policy_version")}
        by_day = episode_stats(tx, EpisodeFilter(), "day")
        by_operator = episode_stats(tx, EpisodeFilter(), "operator")
    grasp, none = by_version["grasp@1"], by_version[None]
    assert (grasp.episodes, grasp.succeeded, grasp.steps, grasp.human_steps) == (2, 2, 20, 6)
    assert grasp.human_share == 0.3 and none.human_share == 1.0
    assert grasp.switches == {"takeover:motion": 1} == grasp.interventions
    assert grasp.per_episode(grasp.interventions) == {"takeover:motion": 0.5}
    # Episodes start at T0 + 0, 1, 2 s and all end at T0 + 50 s.
    assert grasp.mean_success_s is not None and abs(grasp.mean_success_s - 48.5) < 1e-3
    assert [(g.key, g.episodes) for g in by_day] == [("2025-03-01", 3)]
    assert [(g.key, g.episodes) for g in by_operator] == [(None, 3)]
    hours = (50 + 49 + 48) / 3600
    # julianday() on SQLite is good to about a millisecond.
    assert abs((by_day[0].successes_per_operator_hour or 0) - 3 / hours) < 1e-3
