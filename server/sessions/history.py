"""Every session the database index holds, browsed together with this process's own.

A session this process created is shown from memory: its in-memory state is ahead of the index
(the journal writes off the event loop, ``starting``/``ready`` are never written, the operator
seat is not indexed at all). Every other session belongs to an earlier server run, and
`server.startup` moved whatever that run left live to ``interrupted`` before this one accepted
requests, so for those the index IS the state. The two sets are disjoint by id, so filters,
totals and pages stay exact: the index is queried for the sessions this process does not know.
"""

from __future__ import annotations

import uuid
from collections.abc import Collection, Sequence
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import Select, and_, func, or_, select

from protocol.vocabulary import EpisodeStatus, SessionStatus
from server.catalog import ROBOTS, control_hz
from server.sessions.manager import SessionQuery
from server.sessions.session import LiveSession
from storage.db import Database, EpisodeFilter, Excluded, list_episodes
from storage.db.models import CollectionSession, EpisodeRow, Operator
from storage.recording.ids import episode_recording_id


@dataclass(frozen=True)
class PastEpisode:
    """An episode of a session this process does not run, read from the index (`EpisodeRow`)
    for a session's detail (`server.api.schemas.EpisodeOut`)."""

    index: int
    seed: int | None
    status: EpisodeStatus
    reason: str | None
    steps: int
    started_at: datetime
    ended_at: datetime | None
    sim_time: float | None
    reset_options: dict[str, Any]
    rewound_from: dict[str, Any] | None = None
    """A rewind's branch: ``episode``, ``episode_id``, ``step`` (``sim_time`` None: the index
    does not keep it)."""


@dataclass(frozen=True)
class PastSession:
    """A session as the index knows it (one this process does not run)."""

    id: str
    task: str
    robot: str
    mode: str
    operator: str | None
    seed: int | None
    status: SessionStatus
    failure: str | None
    created_at: datetime
    ended_at: datetime | None
    control_hz: float
    episodes_count: int
    last_episode: int | None


AnySession = LiveSession | PastSession


def parse_session_id(session_id: str) -> uuid.UUID | None:
    """The id as the index stores it; None for a string that cannot be a session id."""
    try:
        return uuid.UUID(session_id)
    except ValueError:
        return None


class SessionHistory:
    """Read-only queries over the ``sessions`` and ``episodes`` tables; blocking (call it from
    a thread, as the routes do)."""

    def __init__(self, database: Database) -> None:
        self.database = database

    def page(self, query: SessionQuery, exclude: Collection[str], *, offset: int, limit: int
             ) -> tuple[list[PastSession], int]:
        """Sessions matching `query` whose ids are not in `exclude`, newest first (ties: id
        descending, as `storage.db.list_sessions` orders): the page and the total."""
        matching = _where(_with_operator_name(), query, exclude)
        with self.database.read() as tx:
            total = int(tx.scalar(select(func.count()).select_from(matching.subquery())) or 0)
            rows = list(tx.execute(
                matching.order_by(CollectionSession.created_at.desc(),
                                  CollectionSession.id.desc())
                .offset(offset).limit(limit)
            ))
            counts = _episode_counts(tx, [row.id for row, _ in rows])
        return [_past(row, name, *counts.get(row.id, (0, None))) for row, name in rows], total

    def find(self, session_id: str) -> PastSession | None:
        key = parse_session_id(session_id)
        if key is None:
            return None
        with self.database.read() as tx:
            found = tx.execute(_with_operator_name().where(CollectionSession.id == key)).first()
            if found is None:
                return None
            count, last = _episode_counts(tx, [key]).get(key, (0, None))
            return _past(found[0], found[1], count, last)

    def episodes(self, session_id: str) -> list[PastEpisode]:
        """The session's episodes in order, as indexed."""
        key = parse_session_id(session_id)
        if key is None:
            return []
        with self.database.read() as tx:  # a session's detail lists its abandoned branches
            # and the episodes reviewers excluded too: it is the session's record, not a selection
            rows = list_episodes(tx, EpisodeFilter(session_id=key, sort="started_at", limit=None,
                                                   rewound=Excluded.INCLUDE,
                                                   excluded=Excluded.INCLUDE))
        rows.sort(key=lambda e: e.index_in_session)
        index_of = {e.id: e.index_in_session for e in rows}

        def link(e: EpisodeRow) -> dict[str, Any] | None:
            source = index_of.get(e.rewound_from_episode_id) if e.rewound_from_episode_id else None
            if source is None or e.rewound_from_step is None:
                return None
            return {"episode": source, "episode_id": episode_recording_id(str(key), source),
                    "step": e.rewound_from_step, "sim_time": None}

        return [PastEpisode(index=e.index_in_session, seed=e.seed, status=e.status,
                            reason=e.failure_reason, steps=e.step_count, started_at=e.started_at,
                            ended_at=e.ended_at, sim_time=e.sim_duration_s,
                            reset_options=dict(e.reset_options or {}), rewound_from=link(e))
                for e in rows]


def browse(live: Sequence[LiveSession], history: SessionHistory, query: SessionQuery,
           known: Collection[str]) -> tuple[list[AnySession], int]:
    """One page of `live` (this process's sessions matching `query`, newest first) merged with
    the indexed sessions not in `known`, newest first; and the total of both.

    The first ``offset + limit`` places of the merged order hold at least
    ``offset + limit - len(live)`` indexed sessions, so the index is asked only from there
    on; every indexed session it skips lies before the page.
    """
    offset, limit = query.offset, query.limit
    skipped = max(0, offset - len(live))
    past, past_total = history.page(query, known, offset=skipped,
                                    limit=offset + limit - skipped)
    merged: list[AnySession] = sorted([*live, *past], key=_newest_first, reverse=True)
    return merged[offset - skipped:offset - skipped + limit], len(live) + past_total


def _newest_first(session: AnySession) -> tuple[datetime, str]:
    return session.created_at, session.id


# A session row and its operator's name (None without one).
_SessionAndOperator = Select[CollectionSession, str | None]


def _with_operator_name() -> _SessionAndOperator:
    return (select(CollectionSession, Operator.name)
            .outerjoin(Operator, Operator.id == CollectionSession.operator_id))


def _where(statement: _SessionAndOperator, query: SessionQuery, exclude: Collection[str]
           ) -> _SessionAndOperator:
    """`statement` narrowed to `query`."""
    table = CollectionSession
    if query.status is not None:
        # The index and the API share the status words: an indexed session is shown as it is
        # stored (the journal never stores ``ready``, so that filter finds none here).
        statement = statement.where(table.status == query.status)
    for name in ("task", "robot", "mode"):
        value = getattr(query, name)
        if value is not None:
            statement = statement.where(getattr(table, name) == value)
    if query.operator is not None:
        statement = statement.where(
            table.operator_id.in_(select(Operator.id).where(Operator.name == query.operator)))
    if query.created_after is not None:
        statement = statement.where(table.created_at >= query.created_after)
    if query.created_before is not None:
        statement = statement.where(table.created_at < query.created_before)
    if query.after is not None:  # newest first: created earlier, or as early with a smaller id
        moment, last = query.after
        key = parse_session_id(last)
        statement = statement.where(or_(table.created_at < moment, and_(
            table.created_at == moment, table.id < key)) if key is not None
            else table.created_at < moment)
    keys = [key for key in map(parse_session_id, exclude) if key is not None]
    if keys:
        statement = statement.where(table.id.not_in(keys))
    return statement


def _episode_counts(tx: Any, keys: list[uuid.UUID]) -> dict[uuid.UUID, tuple[int, int | None]]:
    if not keys:
        return {}
    rows = tx.execute(select(EpisodeRow.session_id, func.count(),
                             func.max(EpisodeRow.index_in_session))
                      .where(EpisodeRow.session_id.in_(keys)).group_by(EpisodeRow.session_id))
    return {key: (int(count), last) for key, count, last in rows}


def _past(row: CollectionSession, operator: str | None, episodes: int, last: int | None
          ) -> PastSession:
    return PastSession(
        id=str(row.id), task=row.task, robot=row.robot, mode=row.mode, operator=operator,
        seed=row.seed, status=row.status, failure=row.end_reason,
        created_at=row.created_at, ended_at=row.ended_at,
        # The rate is the robot's; a robot this build no longer knows has none to report.
        control_hz=control_hz(row.robot) if row.robot in ROBOTS else 0.0,
        episodes_count=episodes, last_episode=last,
    )
