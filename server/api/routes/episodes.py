"""``/api/v1/episodes``: every recorded episode in the index, across sessions and restarts.

Filters are `storage.db.EpisodeFilter`'s — the same ones `tandem export` takes — so a selection
made here exports exactly the same episodes. ``/episodes/{id}`` adds the episode's control
segments (who drove which steps, overall and per body part, and why), and
``/episodes/{id}/events`` its events (every arbiter transition, take-over and failure), as the
journal wrote them to the database.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field

from protocol.vocabulary import (
    LEGACY_EVENT_KINDS,
    BodyPart,
    ControlSource,
    EpisodeStatus,
    EventKind,
)
from server.api.deps import DatabaseDep
from server.api.errors import error_responses, invalid
from server.api.params import (
    KIND_PATTERN,
    EpisodeId,
    EpisodeSort,
    ModeName,
    Offset,
    OperatorFilter,
    RobotName,
    SessionIdFilter,
    StartedAfter,
    StartedBefore,
    TaskName,
    matching,
)
from server.auth.dependencies import AnyRole
from server.auth.principal import Principal
from storage.db import (
    ControlSegment,
    EpisodeFilter,
    EpisodeRow,
    EventRow,
    Transaction,
    count_episodes,
    get_episode,
    list_control_segments,
    list_episodes,
    list_events,
    session_operator_name,
)
from storage.errors import InvalidValueError, NotFoundError

router = APIRouter(prefix="/episodes", tags=["episodes"])


class IndexedEpisode(BaseModel):
    """An episode as the database index holds it (`storage.db.EpisodeRow`), across sessions and
    server runs; a session's detail lists its episodes as `EpisodeOut` instead."""

    id: str = Field(json_schema_extra={"format": "uuid"})
    session_id: str = Field(json_schema_extra={"format": "uuid"})
    index: int
    task: str = Field(description="The session's task (a name `task` filters by).")
    robot: str
    mode: str
    seed: int | None
    status: EpisodeStatus
    failure_reason: str | None
    steps: int
    sim_duration_s: float | None
    recording_key: str | None
    rewound_from_episode_id: str | None = Field(
        None, json_schema_extra={"format": "uuid"},
        description="A branch a rewind started: the episode it continues (the abandoned "
                    "branch, left out of the lists unless `status` names `rewound`).")
    rewound_from_step: int | None = Field(
        None, description="The step of that episode whose recorded state this one starts from.")
    started_at: datetime
    ended_at: datetime | None


class ControlSegmentOut(BaseModel):
    """Steps ``[start_step, end_step)`` driven by ``source`` (``end_step`` null while open):
    ``source`` held the robot's authority; ``arm_source`` and ``hand_source`` produced each
    part's commands."""

    ordinal: int
    source: ControlSource
    arm_source: ControlSource = Field(description="Who produced the arm's commands.")
    hand_source: ControlSource = Field(description="Who produced the hand's commands (the "
                                                   "copilot: `policy:hand` under `human`).")
    trigger: str = Field(description="What handed control to `source`: manual | switcher | "
                                     "failure:<reason> | takeover:<button|motion>.")
    start_step: int
    end_step: int | None
    start_sim_time: float | None
    end_sim_time: float | None


class EpisodeDetail(IndexedEpisode):
    control_segments: list[ControlSegmentOut]
    steps_by_source: dict[ControlSource, int] = Field(
        description="Steps each overall control source drove, over the closed segments.")
    steps_by_part: dict[BodyPart, dict[ControlSource, int]] = Field(
        description="Steps each source drove per body part (`arm`, `hand`; each listed), over "
                    "the closed segments.")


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


def _out(row: EpisodeRow) -> IndexedEpisode:
    return IndexedEpisode(
        id=str(row.id), session_id=str(row.session_id), index=row.index_in_session,
        task=row.task, robot=row.robot, mode=row.mode, seed=row.seed, status=row.status,
        failure_reason=row.failure_reason, steps=row.step_count,
        rewound_from_episode_id=(str(row.rewound_from_episode_id)
                                 if row.rewound_from_episode_id is not None else None),
        rewound_from_step=row.rewound_from_step,
        sim_duration_s=row.sim_duration_s, recording_key=row.recording_key,
        started_at=row.started_at, ended_at=row.ended_at,
    )


# Older names of event kinds (the index used them before migration 0004): a client that asks
# by one gets the events of its kind.
_LEGACY_KINDS = "; ".join(f"`{old}` is the old name of `{new}` and finds the same events"
                          for old, new in LEGACY_EVENT_KINDS.items())

STATUSES = ", ".join(EpisodeStatus)
_ONE_STATUS = f" *(?:{'|'.join(EpisodeStatus)}) *"
STATUS_LIST = f"^{_ONE_STATUS}(?:,{_ONE_STATUS})*$"
"""Comma-separated episode statuses (one at least)."""


@router.get("", response_model=EpisodePage, responses=error_responses(422))
async def list_indexed_episodes(
    principal: AnyRole,
    database: DatabaseDep,
    task: TaskName | None = None,
    robot: RobotName | None = None,
    mode: ModeName | None = None,
    operator: OperatorFilter = None,
    session_id: SessionIdFilter = None,
    status: Annotated[str | None, Query(
        json_schema_extra={"pattern": STATUS_LIST},
        description=f"Any of these statuses, comma-separated: {STATUSES}."
    ), matching(STATUS_LIST, f"comma-separated statuses of {STATUSES}")] = None,
    control_source: Annotated[ControlSource | None, Query(
        description="Only episodes with at least one control segment of this source, "
                    "overall or as the arm's or the hand's source (`human:correction`: the "
                    "DAgger corrections; `policy:hand`: the copilot's hand policy)."
    )] = None,
    started_after: StartedAfter = None,
    started_before: StartedBefore = None,
    sort: Annotated[EpisodeSort, Query(
        description="Order: a key, `-` in front for descending (ties broken by id).")
    ] = "-started_at",
    limit: Annotated[int, Query(ge=1, le=1000, description="At most this many.")] = 100,
    offset: Offset = 0,
) -> EpisodePage:
    """Episodes newest first (``sort``), filtered (AND) and paginated. An operator key lists
    the episodes of its own operator's sessions only."""
    if started_after is not None and started_before is not None \
            and started_after >= started_before:
        raise invalid(["query", "started_before"],
                      f"started_before ({started_before.isoformat()}) must be after "
                      f"started_after ({started_after.isoformat()})")
    if not principal.may_list(operator):
        return EpisodePage(items=[], total=0, limit=limit, offset=offset)
    operator = principal.listing_operator(operator)
    given = {"task": task, "robot": robot, "mode": mode, "operator": operator,
             "session_id": session_id, "status": status, "control_source": control_source,
             "started_after": started_after, "started_before": started_before,
             "sort": sort, "limit": limit, "offset": offset}
    try:
        criteria = EpisodeFilter.from_mapping({k: v for k, v in given.items() if v is not None})
    except InvalidValueError as exc:
        raise invalid(["query"], str(exc)) from None

    def query() -> tuple[list[EpisodeRow], int]:
        with database.read() as tx:
            return list_episodes(tx, criteria), count_episodes(tx, criteria)

    rows, total = await asyncio.to_thread(query)
    return EpisodePage(items=[_out(r) for r in rows], total=total, limit=limit, offset=offset)


def _load_episode(tx: Transaction, episode_id: str, principal: Principal) -> EpisodeRow:
    """The episode row, or the HTTP error an unknown id deserves; someone else's episode (as an
    operator key sees it) is unknown too."""
    try:
        row = get_episode(tx, episode_id)
    except InvalidValueError:  # the path's pattern already refused it
        raise invalid(["path", "episode_id"], f"episode id must be a UUID, got {episode_id!r}"
                      ) from None
    except NotFoundError:
        raise NotFoundError(f"no episode {episode_id!r}") from None
    if not principal.sees_everything \
            and not principal.owns(session_operator_name(tx, row.session_id)):
        raise NotFoundError(f"no episode {episode_id!r}")
    return row


@router.get("/{episode_id}", response_model=EpisodeDetail,
            responses=error_responses((404, "No episode with this id."), 422))
async def get_indexed_episode(principal: AnyRole, episode_id: EpisodeId, database: DatabaseDep
                              ) -> EpisodeDetail:
    """One episode with its control segments, in order."""

    def query() -> tuple[EpisodeRow, list[ControlSegment]]:
        with database.read() as tx:
            row = _load_episode(tx, episode_id, principal)
            return row, list_control_segments(tx, row.id)

    row, segments = await asyncio.to_thread(query)
    out = [ControlSegmentOut(ordinal=s.ordinal, source=s.source, arm_source=s.arm_source,
                             hand_source=s.hand_source, trigger=s.trigger,
                             start_step=s.start_step, end_step=s.end_step,
                             start_sim_time=s.start_sim_time, end_sim_time=s.end_sim_time)
           for s in segments]
    by_source: dict[ControlSource, int] = {}
    by_part: dict[BodyPart, dict[ControlSource, int]] = {part: {} for part in BodyPart}
    for segment in out:
        if segment.end_step is not None:
            steps = segment.end_step - segment.start_step
            by_source[segment.source] = by_source.get(segment.source, 0) + steps
            for part, source in ((BodyPart.ARM, segment.arm_source),
                                 (BodyPart.HAND, segment.hand_source)):
                by_part[part][source] = by_part[part].get(source, 0) + steps
    return EpisodeDetail(**_out(row).model_dump(), control_segments=out,
                         steps_by_source=by_source, steps_by_part=by_part)


@router.get("/{episode_id}/events", response_model=EventPage,
            responses=error_responses((404, "No episode with this id."), 422))
async def list_episode_events(
    principal: AnyRole,
    episode_id: EpisodeId,
    database: DatabaseDep,
    kind: Annotated[str | None, Query(
        max_length=64, json_schema_extra={"pattern": KIND_PATTERN},
        description=f"Only events of this kind (`{EventKind.CONTROL}`, "
                    f"`{EventKind.EPISODE_START}`, ...); {_LEGACY_KINDS}.",
    ), matching(KIND_PATTERN, "an event kind (a-z, 0-9, '_.:-', starting with a letter)")
    ] = None,
    limit: Annotated[int, Query(ge=1, le=1000, description="At most this many.")] = 200,
    offset: Offset = 0,
) -> EventPage:
    """The episode's events in the order they happened (``kind``: only those of that kind)."""

    def query() -> list[EventRow]:
        with database.read() as tx:
            row = _load_episode(tx, episode_id, principal)
            return list_events(tx, episode_id=row.id, kind=kind)

    events = await asyncio.to_thread(query)
    page = events[offset:offset + limit]
    return EventPage(items=[EventOut(kind=e.kind, step=e.step, sim_time=e.sim_time,
                                     occurred_at=e.occurred_at, payload=dict(e.payload))
                            for e in page],
                     total=len(events), limit=limit, offset=offset)
