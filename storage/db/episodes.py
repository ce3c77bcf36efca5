"""Episodes: create, finish, mark interrupted, and list with the shared :class:`EpisodeFilter`."""

from __future__ import annotations

import uuid
from collections.abc import Collection
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import ColumnElement, Select, exists, false, func, or_, select
from sqlalchemy.orm import aliased

from storage.db.control import close_open_segment
from storage.db.cursor import Cursor, after, encode_cursor
from storage.db.database import Transaction
from storage.db.filters import EpisodeFilter, Excluded, sort_key
from storage.db.models import (
    CollectionSession,
    ControlSegment,
    DatasetEpisode,
    EpisodeRow,
    Operator,
    PolicyVersion,
)
from storage.db.review_models import (
    EXCLUDE_TAG,
    EpisodeQualityFlag,
    EpisodeReview,
    EpisodeTag,
)
from storage.db.rows import fetch, insert, json_object, non_negative_int, optional_float
from storage.db.types import require_utc, utc_now
from storage.db.vocabulary import (
    FINAL_SESSION_STATUSES,
    FINISHED_EPISODE_STATUSES,
    HUMAN_SOURCES,
    EpisodeStatus,
    SessionStatus,
    parse_enum,
)
from storage.errors import ConflictError, InvalidStateError, InvalidValueError

_CREATE_ATTEMPTS = 3  # two writers racing for the same index_in_session: retry on the loser


def create_episode(
    tx: Transaction,
    session_id: uuid.UUID | str,
    *,
    seed: int | None = None,
    reset_options: dict[str, Any] | None = None,
    control_hz: float | None = None,
    recording_key: str | None = None,
    started_at: datetime | None = None,
    extra: dict[str, Any] | None = None,
    rewound_from: tuple[uuid.UUID | str, int] | None = None,
) -> EpisodeRow:
    """A new ``running`` episode, next in its session; task/robot/mode come from the session.
    `rewound_from`: the episode of the same session this one continues after a rewind, and the
    step of it whose state this one starts from."""
    session = fetch(tx, CollectionSession, session_id)
    branch_of, branch_step = None, None
    if rewound_from is not None:
        branch = fetch(tx, EpisodeRow, rewound_from[0])
        if branch.session_id != session.id:
            raise InvalidValueError(f"episode {branch.id} is of another session; a rewind "
                                    "continues an episode of its own session")
        branch_of, branch_step = branch.id, non_negative_int(rewound_from[1], "rewound_from step")
    if session.status in FINAL_SESSION_STATUSES:
        raise InvalidStateError(f"session {session.id} is {session.status}; no new episodes")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        raise InvalidValueError(f"seed must be an integer, got {seed!r}")
    hz = optional_float(control_hz, "control_hz")
    if hz is not None and hz <= 0:
        raise InvalidValueError(f"control_hz must be positive, got {control_hz}")
    for attempt in range(_CREATE_ATTEMPTS):
        next_index = tx.scalar(
            select(func.coalesce(func.max(EpisodeRow.index_in_session) + 1, 0)).where(
                EpisodeRow.session_id == session.id
            )
        )
        row = EpisodeRow(
            session_id=session.id,
            index_in_session=int(next_index or 0),
            task=session.task,
            robot=session.robot,
            mode=session.mode,
            seed=seed,
            reset_options=json_object(reset_options, "reset_options"),
            control_hz=hz,
            recording_key=_key(recording_key),
            status=EpisodeStatus.RUNNING,
            step_count=0,
            started_at=utc_now() if started_at is None else require_utc(started_at, "started_at"),
            extra=json_object(extra, "extra"),
            rewound_from_episode_id=branch_of,
            rewound_from_step=branch_step,
        )
        try:
            return insert(tx, row, f"episode {next_index} of session {session.id} exists")
        except ConflictError:
            if attempt == _CREATE_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")


def get_episode(tx: Transaction, episode_id: uuid.UUID | str) -> EpisodeRow:
    return fetch(tx, EpisodeRow, episode_id)


def list_episodes(tx: Transaction, criteria: EpisodeFilter | None = None, *,
                  cursor: Cursor | None = None) -> list[EpisodeRow]:
    """Episodes matching ``criteria``, sorted and paged as it says; with a ``cursor``
    (`storage.db.cursor`, of the same sort), those after it."""
    criteria = criteria or EpisodeFilter()
    query = _where(select(EpisodeRow), criteria)
    if cursor is not None:
        query = query.where(after(getattr(EpisodeRow, sort_key(criteria.sort)[0]), EpisodeRow.id,
                                  cursor))
    return list(tx.scalars(_order_and_page(query, criteria)))


def episode_cursor(row: EpisodeRow, sort: str) -> str:
    """The cursor of the position after ``row`` in the ``sort`` order."""
    return encode_cursor(sort, getattr(row, sort_key(sort)[0]), row.id)


def filtered_episode_ids(criteria: EpisodeFilter) -> Select[Any]:
    """``SELECT episodes.id`` of every episode matching ``criteria`` (no order, no page)."""
    return _where(select(EpisodeRow.id), criteria)


def where_matching(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    """``query``, which selects from ``episodes`` (maybe joined), narrowed to the episodes
    matching ``criteria``: the statistics aggregate that way, with no ``IN (subquery)``."""
    return _where(query, criteria)


def count_episodes(tx: Transaction, criteria: EpisodeFilter | None = None) -> int:
    """How many episodes match ``criteria`` (limit and offset ignored)."""
    criteria = criteria or EpisodeFilter()
    return int(tx.scalar(_where(select(func.count()).select_from(EpisodeRow), criteria)) or 0)


def finish_episode(
    tx: Transaction,
    episode_id: uuid.UUID | str,
    *,
    status: EpisodeStatus | str,
    step_count: int,
    ended_at: datetime | None = None,
    sim_duration_s: float | None = None,
    failure_reason: str | None = None,
    recording_key: str | None = None,
) -> EpisodeRow:
    """End a running episode as succeeded, failed or aborted; its open segment is closed."""
    outcome = parse_enum(EpisodeStatus, status, "episode status")
    if outcome not in FINISHED_EPISODE_STATUSES:
        raise InvalidValueError(
            f"finish_episode takes succeeded, failed or aborted, not {outcome} "
            "(use mark_episode_interrupted after a crash)"
        )
    episode = fetch(tx, EpisodeRow, episode_id, for_update=True)
    if episode.status != EpisodeStatus.RUNNING:
        raise InvalidStateError(f"episode {episode.id} is already {episode.status}")
    moment = _end(
        episode, outcome, step_count, ended_at, sim_duration_s, failure_reason, recording_key
    )
    close_open_segment(tx, episode.id, episode.step_count, episode.sim_duration_s, moment)
    tx.flush()
    return episode


def mark_episode_interrupted(
    tx: Transaction,
    episode_id: uuid.UUID | str,
    *,
    step_count: int | None = None,
    reason: str | None = None,
    recording_key: str | None = None,
    ended_at: datetime | None = None,
) -> EpisodeRow:
    """Mark an episode a crash cut short, with what its recovered recording holds.

    Idempotent: recovery that runs twice (the server died during recovery) updates the
    interrupted episode again instead of failing. A finished episode is left alone
    (:class:`InvalidStateError`): its outcome is known.
    """
    episode = fetch(tx, EpisodeRow, episode_id, for_update=True)
    if episode.status in FINISHED_EPISODE_STATUSES:
        raise InvalidStateError(f"episode {episode.id} already finished as {episode.status}")
    steps = episode.step_count if step_count is None else step_count
    when = ended_at if ended_at is not None else episode.ended_at  # a second recovery keeps it
    when = utc_now() if when is None else require_utc(when, "ended_at")
    # Recovery must never fail on clock skew (a worker's clock ahead of the server's).
    when = max(when, episode.started_at)
    moment = _end(
        episode,
        EpisodeStatus.INTERRUPTED,
        steps,
        when,
        episode.sim_duration_s,
        reason or episode.failure_reason,
        recording_key or episode.recording_key,
    )
    close_open_segment(tx, episode.id, episode.step_count, None, moment)
    tx.flush()
    return episode


@dataclass(frozen=True)
class InterruptedRows:
    """What :func:`mark_unfinished_interrupted` changed."""

    episodes: list[EpisodeRow]
    sessions: list[CollectionSession]


def mark_unfinished_interrupted(
    tx: Transaction, *, reason: str, at: datetime | None = None,
    servers: Collection[str | None] | None = None,
) -> InterruptedRows:
    """Every still-running episode and live session becomes ``interrupted``.

    ``servers``: only the sessions those servers run (``None`` in it: sessions no server is
    recorded for, from before servers were) and their episodes: what a restarting server left
    (its own id and None) or what a dead one left (`storage.db.servers.reap_expired_servers`).
    None: every one, for a database one server owns. On start, run it after recovering
    recordings (and marking those episodes with their recovered step counts), so nothing stays
    ``running`` forever.
    """
    moment = utc_now() if at is None else require_utc(at, "at")
    owned = None if servers is None else _run_by(servers)
    episodes = select(EpisodeRow).where(EpisodeRow.status == EpisodeStatus.RUNNING)
    if owned is not None:
        episodes = episodes.where(
            EpisodeRow.session_id.in_(select(CollectionSession.id).where(owned)))
    running = list(tx.scalars(episodes.with_for_update()))
    for episode in running:
        mark_episode_interrupted(tx, episode.id, reason=reason, ended_at=moment)
    sessions = select(CollectionSession).where(
        CollectionSession.status.not_in(FINAL_SESSION_STATUSES))
    if owned is not None:
        sessions = sessions.where(owned)
    live = list(tx.scalars(sessions.with_for_update()))
    for session in live:
        session.status = SessionStatus.INTERRUPTED
        session.ended_at = moment
        session.end_reason = reason
    tx.flush()
    return InterruptedRows(episodes=running, sessions=live)


def _run_by(servers: Collection[str | None]) -> ColumnElement[bool]:
    """The sessions `servers` run (None among them: those no server is recorded for)."""
    ids = [server for server in servers if server is not None]
    conditions = [CollectionSession.server_id.in_(ids)] if ids else []
    if None in servers:
        conditions.append(CollectionSession.server_id.is_(None))
    return or_(*conditions) if conditions else false()


def _end(
    episode: EpisodeRow,
    status: EpisodeStatus,
    step_count: int,
    ended_at: datetime | None,
    sim_duration_s: float | None,
    failure_reason: str | None,
    recording_key: str | None,
) -> datetime:
    moment = utc_now() if ended_at is None else require_utc(ended_at, "ended_at")
    if moment < episode.started_at:
        raise InvalidValueError(
            f"ended_at {moment} is before the episode started ({episode.started_at})"
        )
    duration = optional_float(sim_duration_s, "sim_duration_s")
    if duration is not None and duration < 0:
        raise InvalidValueError(f"sim_duration_s must be non-negative, got {duration}")
    steps = non_negative_int(step_count, "step_count")
    key = _key(recording_key)
    # Everything is validated above: a refused call must leave the row untouched.
    episode.status = status
    episode.step_count = steps
    episode.ended_at = moment
    episode.sim_duration_s = duration
    episode.failure_reason = failure_reason
    if key is not None:
        episode.recording_key = key
    return moment


def _key(recording_key: str | None) -> str | None:
    if recording_key is not None and (not isinstance(recording_key, str) or not recording_key):
        raise InvalidValueError(f"recording_key must be a non-empty string, got {recording_key!r}")
    return recording_key


def _where(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    if criteria.task is not None:
        query = query.where(EpisodeRow.task == criteria.task)
    if criteria.robot is not None:
        query = query.where(EpisodeRow.robot == criteria.robot)
    if criteria.mode is not None:
        query = query.where(EpisodeRow.mode == criteria.mode)
    if criteria.session_id is not None:
        query = query.where(EpisodeRow.session_id == criteria.session_id)
    if criteria.operator_id is not None or criteria.operator is not None:
        sessions = select(CollectionSession.id)
        if criteria.operator_id is not None:
            sessions = sessions.where(CollectionSession.operator_id == criteria.operator_id)
        if criteria.operator is not None:
            sessions = sessions.join(Operator, Operator.id == CollectionSession.operator_id).where(
                Operator.name == criteria.operator
            )
        query = query.where(EpisodeRow.session_id.in_(sessions))
    if criteria.dataset_id is not None:
        members = select(DatasetEpisode.episode_id).where(
            DatasetEpisode.dataset_id == criteria.dataset_id
        )
        query = query.where(EpisodeRow.id.in_(members))
    if criteria.status:
        query = query.where(EpisodeRow.status.in_(criteria.status))
    if criteria.control_source is not None:
        # The overall source or either part's: the copilot's hand policy drives no step on its
        # own, yet `policy:hand` finds the episodes where it drove the hand.
        source = criteria.control_source
        query = query.where(
            exists().where(
                ControlSegment.episode_id == EpisodeRow.id,
                or_(
                    ControlSegment.source == source,
                    ControlSegment.arm_source == source,
                    ControlSegment.hand_source == source,
                ),
            )
        )
    if criteria.started_after is not None:
        query = query.where(EpisodeRow.started_at >= criteria.started_after)
    if criteria.started_before is not None:
        query = query.where(EpisodeRow.started_at < criteria.started_before)
    return _where_control(_where_review(_where_rewound(query, criteria), criteria), criteria)


def abandoned_branch() -> Any:
    """An episode a rewind abandoned: ended ``rewound``, or another episode continues it (one
    that ended otherwise, e.g. ``failed``, and was then rewound to before its failure)."""
    successor = aliased(EpisodeRow)
    # IN (an uncorrelated list), not a correlated EXISTS: SQLite evaluates the list once,
    # where the EXISTS cost a lookup per row (10 ms of every 10 000-episode count).
    return or_(EpisodeRow.status == EpisodeStatus.REWOUND,
               EpisodeRow.id.in_(select(successor.rewound_from_episode_id)
                                 .where(successor.rewound_from_episode_id.is_not(None))))


def rewound_successors(tx: Transaction, episode_id: uuid.UUID | str) -> list[uuid.UUID]:
    """The episodes a rewind of `episode_id` started (its branches), oldest first."""
    episode = fetch(tx, EpisodeRow, episode_id)
    return list(tx.scalars(select(EpisodeRow.id)
                          .where(EpisodeRow.rewound_from_episode_id == episode.id)
                          .order_by(EpisodeRow.index_in_session)))


def _where_rewound(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    if criteria.rewound == Excluded.OMIT and EpisodeStatus.REWOUND not in criteria.status:
        query = query.where(~abandoned_branch())  # status "rewound" asks for them by name
    elif criteria.rewound == Excluded.ONLY:
        query = query.where(abandoned_branch())
    return query


def _tagged(tag: str) -> Any:
    return exists().where(EpisodeTag.episode_id == EpisodeRow.id, EpisodeTag.tag == tag)


def _where_review(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    if criteria.excluded == Excluded.OMIT:
        query = query.where(~_tagged(EXCLUDE_TAG))
    elif criteria.excluded == Excluded.ONLY:
        query = query.where(_tagged(EXCLUDE_TAG))
    for tag in criteria.tags:
        query = query.where(_tagged(tag))
    if criteria.failure_reason is not None:
        query = query.where(exists().where(
            EpisodeReview.episode_id == EpisodeRow.id,
            EpisodeReview.failure_reason == criteria.failure_reason))
    for flag in criteria.quality_flags:
        query = query.where(exists().where(EpisodeQualityFlag.episode_id == EpisodeRow.id,
                                           EpisodeQualityFlag.flag == flag))
    return query


def _where_control(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    if criteria.policy_version is not None:
        kind, version = criteria.policy_version.rsplit("@", 1)
        query = query.where(exists().where(
            ControlSegment.episode_id == EpisodeRow.id,
            ControlSegment.policy_version_id == PolicyVersion.id,
            PolicyVersion.kind == kind, PolicyVersion.version == int(version)))
    if criteria.min_interventions is not None or criteria.max_interventions is not None:
        count = (select(func.count()).where(ControlSegment.episode_id == EpisodeRow.id,
                                            ControlSegment.ordinal > 0,
                                            ControlSegment.source.in_(HUMAN_SOURCES))
                 .scalar_subquery())
        if criteria.min_interventions is not None:
            query = query.where(count >= criteria.min_interventions)
        if criteria.max_interventions is not None:
            query = query.where(count <= criteria.max_interventions)
    if criteria.min_human_share is not None or criteria.max_human_share is not None:
        human = (select(func.coalesce(func.sum(ControlSegment.end_step
                                               - ControlSegment.start_step), 0))
                 .where(ControlSegment.episode_id == EpisodeRow.id,
                        ControlSegment.end_step.is_not(None),
                        ControlSegment.source.in_(HUMAN_SOURCES))
                 .scalar_subquery())
        # share * steps, not human / steps: no division, and an episode of 0 steps has share 0.
        if criteria.min_human_share is not None:
            query = query.where(human >= criteria.min_human_share * EpisodeRow.step_count)
            if criteria.min_human_share > 0:
                query = query.where(EpisodeRow.step_count > 0)
        if criteria.max_human_share is not None:
            query = query.where(human <= criteria.max_human_share * EpisodeRow.step_count)
    return query


def _order_and_page(query: Select[Any], criteria: EpisodeFilter) -> Select[Any]:
    name, descending = sort_key(criteria.sort)
    column = getattr(EpisodeRow, name)
    ordered = column.desc() if descending else column.asc()
    tiebreak = EpisodeRow.id.desc() if descending else EpisodeRow.id.asc()
    query = query.order_by(ordered.nulls_last(), tiebreak)  # same NULL order on both backends
    if criteria.offset:
        query = query.offset(criteria.offset)
    if criteria.limit is not None:
        query = query.limit(criteria.limit)
    return query
