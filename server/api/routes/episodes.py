"""``/api/v1/episodes``: every recorded episode in the index, across sessions and restarts.

Filters are `storage.db.EpisodeFilter`'s — the same ones `tandem export` takes — so a selection
made here exports exactly the same episodes. ``/episodes/{id}`` adds the episode's control
segments (who drove which steps, and why), and ``/episodes/{id}/events`` its events (every
arbiter transition, take-over and failure), as the journal wrote them to the database.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel

from server.api.deps import DatabaseDep
from storage.db import (
    EpisodeFilter,
    count_episodes,
    get_episode,
    list_control_segments,
    list_episodes,
    list_events,
)
from storage.errors import InvalidValueError, NotFoundError

router = APIRouter(prefix="/episodes", tags=["episodes"])


class IndexedEpisode(BaseModel):
    id: str
    session_id: str
    index: int
    task: str
    robot: str
    mode: str
    seed: int | None
    status: str
    failure_reason: str | None
    steps: int
    sim_duration_s: float | None
    recording_key: str | None
    started_at: datetime
    ended_at: datetime | None


class ControlSegmentOut(BaseModel):
    """Steps ``[start_step, end_step)`` driven by ``source`` (``end_step`` null while open)."""

    ordinal: int
    source: str
    trigger: str
    start_step: int
    end_step: int | None
    start_sim_time: float | None
    end_sim_time: float | None


class EpisodeDetail(IndexedEpisode):
    control_segments: list[ControlSegmentOut]
    steps_by_source: dict[str, int]
    """Steps each control source drove, over the closed segments."""


class EventOut(BaseModel):
    kind: str
    step: int | None
    sim_time: float | None
    occurred_at: datetime
    payload: dict[str, Any]


class EventPage(BaseModel):
    items: list[EventOut]
    total: int
    limit: int
    offset: int


class EpisodePage(BaseModel):
    items: list[IndexedEpisode]
    total: int
    limit: int
    offset: int


def _out(row: Any) -> IndexedEpisode:
    return IndexedEpisode(
        id=str(row.id), session_id=str(row.session_id), index=row.index_in_session,
        task=row.task, robot=row.robot, mode=row.mode, seed=row.seed, status=str(row.status),
        failure_reason=row.failure_reason, steps=row.step_count,
        sim_duration_s=row.sim_duration_s, recording_key=row.recording_key,
        started_at=row.started_at, ended_at=row.ended_at,
    )


@router.get("", response_model=EpisodePage)
async def list_indexed_episodes(
    database: DatabaseDep,
    task: str | None = None,
    robot: str | None = None,
    mode: str | None = None,
    operator: str | None = None,
    session_id: str | None = None,
    status: Annotated[str | None, Query(description="comma-separated statuses")] = None,
    control_source: str | None = None,
    started_after: datetime | None = None,
    started_before: datetime | None = None,
    sort: str = "-started_at",
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> EpisodePage:
    """Episodes newest first (``sort``), filtered (AND) and paginated."""
    given = {"task": task, "robot": robot, "mode": mode, "operator": operator,
             "session_id": session_id, "status": status, "control_source": control_source,
             "started_after": started_after.isoformat() if started_after else None,
             "started_before": started_before.isoformat() if started_before else None,
             "sort": sort, "limit": str(limit), "offset": str(offset)}
    try:
        criteria = EpisodeFilter.from_mapping({k: v for k, v in given.items() if v is not None})
    except InvalidValueError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None

    def query() -> tuple[list[Any], int]:
        with database.read() as tx:
            return list_episodes(tx, criteria), count_episodes(tx, criteria)

    rows, total = await asyncio.to_thread(query)
    return EpisodePage(items=[_out(r) for r in rows], total=total, limit=limit, offset=offset)


def _load_episode(tx: Any, episode_id: str) -> Any:
    """The episode row, or the HTTP error a bad or unknown id deserves."""
    try:
        return get_episode(tx, episode_id)
    except InvalidValueError:
        raise HTTPException(status_code=422, detail=f"episode id must be a UUID, got {episode_id!r}"
                            ) from None
    except NotFoundError:
        raise HTTPException(status_code=404, detail=f"no episode {episode_id!r}") from None


@router.get("/{episode_id}", response_model=EpisodeDetail)
async def get_indexed_episode(episode_id: str, database: DatabaseDep) -> EpisodeDetail:
    """One episode with its control segments, in order."""

    def query() -> tuple[Any, list[Any]]:
        with database.read() as tx:
            row = _load_episode(tx, episode_id)
            return row, list_control_segments(tx, row.id)

    row, segments = await asyncio.to_thread(query)
    out = [ControlSegmentOut(ordinal=s.ordinal, source=str(s.source), trigger=s.trigger,
                             start_step=s.start_step, end_step=s.end_step,
                             start_sim_time=s.start_sim_time, end_sim_time=s.end_sim_time)
           for s in segments]
    by_source: dict[str, int] = {}
    for segment in out:
        if segment.end_step is not None:
            by_source[segment.source] = (by_source.get(segment.source, 0)
                                         + segment.end_step - segment.start_step)
    return EpisodeDetail(**_out(row).model_dump(), control_segments=out, steps_by_source=by_source)


@router.get("/{episode_id}/events", response_model=EventPage)
async def list_episode_events(
    episode_id: str,
    database: DatabaseDep,
    kind: str | None = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 200,
    offset: Annotated[int, Query(ge=0)] = 0,
) -> EventPage:
    """The episode's events in the order they happened (``kind``: only those of that kind)."""

    def query() -> list[Any]:
        with database.read() as tx:
            row = _load_episode(tx, episode_id)
            return list_events(tx, episode_id=row.id, kind=kind)

    events = await asyncio.to_thread(query)
    page = events[offset:offset + limit]
    return EventPage(items=[EventOut(kind=e.kind, step=e.step, sim_time=e.sim_time,
                                     occurred_at=e.occurred_at, payload=dict(e.payload))
                            for e in page],
                     total=len(events), limit=limit, offset=offset)
