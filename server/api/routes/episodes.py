"""``/api/v1/episodes``: every recorded episode in the index, across sessions and restarts.

Filters are `storage.db.EpisodeFilter`'s — the same ones `tandem export` takes — so a selection
made here exports exactly the same episodes.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel

from server.api.deps import DatabaseDep
from storage.db import EpisodeFilter, count_episodes, list_episodes
from storage.errors import InvalidValueError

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
