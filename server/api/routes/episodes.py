"""``/api/v1/episodes``: every recorded episode in the index, across sessions and restarts.

Filters are `storage.db.EpisodeFilter`'s — the same ones `tandem export` takes — so a selection
made here exports exactly the same episodes. ``/episodes/{id}`` adds the episode's control
segments (who drove which steps, overall and per body part, and why), and
``/episodes/{id}/events`` its events (every arbiter transition, take-over and failure), as the
journal wrote them to the database.
"""

from __future__ import annotations

import asyncio
import uuid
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
from server.api.episode_selection import EpisodeSelection, visible_to
from server.api.errors import error_responses, invalid
from server.api.params import (
    KIND_PATTERN,
    EpisodeId,
    EpisodeSort,
    Offset,
    matching,
)
from server.auth.dependencies import AnyRole
from server.auth.principal import Principal
from storage.db import (
    ControlSegment,
    EpisodeRow,
    EventRow,
    Transaction,
    count_episodes,
    decode_cursor,
    episode_flags,
    episode_tags,
    get_episode,
    list_control_segments,
    list_episodes,
    list_events,
    session_operator_name,
)
from storage.db.episodes import episode_cursor, rewound_successors
from storage.errors import InvalidValueError, NotFoundError

router = APIRouter(prefix="/episodes", tags=["episodes"])
CURSOR_PATTERN = "^[A-Za-z0-9_-]+$"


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
    tags: list[str] = Field(description="Review tags (`exclude` among them for an excluded "
                                        "episode), alphabetically.")
    quality_flags: list[str] = Field(description="Quality flags raised when the recording "
                                                 "closed, alphabetically.")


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
    policy_version_id: uuid.UUID | None = Field(
        None, description="The registered policy version that drove the segment (null: a "
                          "person or hold drove it, or the policy was a shipped checkpoint).")


class EpisodeDetail(IndexedEpisode):
    control_segments: list[ControlSegmentOut]
    rewound_to: list[str] = Field(
        default_factory=list, description="The episodes a rewind of this one started (each "
                                          "names this one in `rewound_from_episode_id`).")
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
    next_cursor: str | None = Field(
        None, description="Pass as `cursor` for the page after this one (same filters and "
                          "`sort`); null on the last page.")


def _out(row: EpisodeRow, tags: list[str] | None = None, flags: list[str] | None = None
         ) -> IndexedEpisode:
    return IndexedEpisode(
        id=str(row.id), session_id=str(row.session_id), index=row.index_in_session,
        task=row.task, robot=row.robot, mode=row.mode, seed=row.seed, status=row.status,
        failure_reason=row.failure_reason, steps=row.step_count,
        rewound_from_episode_id=(str(row.rewound_from_episode_id)
                                 if row.rewound_from_episode_id is not None else None),
        rewound_from_step=row.rewound_from_step,
        sim_duration_s=row.sim_duration_s, recording_key=row.recording_key,
        started_at=row.started_at, ended_at=row.ended_at, tags=tags or [],
        quality_flags=flags or [],
    )


# Older names of event kinds (the index used them before migration 0004): a client that asks
# by one gets the events of its kind.
_LEGACY_KINDS = "; ".join(f"`{old}` is the old name of `{new}` and finds the same events"
                          for old, new in LEGACY_EVENT_KINDS.items())

@router.get("", response_model=EpisodePage, responses=error_responses(422))
async def list_indexed_episodes(
    principal: AnyRole,
    database: DatabaseDep,
    selection: EpisodeSelection,
    sort: Annotated[EpisodeSort, Query(
        description="Order: a key, `-` in front for descending (ties broken by id).")
    ] = "-started_at",
    limit: Annotated[int, Query(ge=1, le=1000, description="At most this many.")] = 100,
    offset: Offset = 0,
    cursor: Annotated[str | None, Query(
        min_length=1, max_length=512, json_schema_extra={"pattern": CURSOR_PATTERN},
        description="The `next_cursor` of the previous page: this page starts after it "
                    "(then `offset` skips from there)."
    ), matching(CURSOR_PATTERN, "a next_cursor as a page gave it")] = None,
) -> EpisodePage:
    """Episodes newest first (``sort``), filtered (AND) and paginated, by cursor (stable while
    episodes arrive; as fast on page 100 as on page 1) or offset. Episodes tagged `exclude`
    are left out unless ``excluded`` says otherwise. An operator key lists the episodes of its
    own operator's sessions only."""
    if not visible_to(selection, principal):
        return EpisodePage(items=[], total=0, limit=limit, offset=offset)
    criteria = selection.criteria(principal, sort=sort, limit=limit, offset=offset)
    try:
        position = decode_cursor(cursor, sort) if cursor is not None else None
    except InvalidValueError as exc:
        raise invalid(["query", "cursor"], str(exc)) from None

    def query() -> tuple[list[EpisodeRow], int, dict[Any, list[str]], dict[Any, list[str]]]:
        with database.read() as tx:
            rows = list_episodes(tx, criteria, cursor=position)
            ids = [row.id for row in rows]
            return rows, count_episodes(tx, criteria), episode_tags(tx, ids), \
                episode_flags(tx, ids)

    rows, total, tags, flags = await asyncio.to_thread(query)
    following = episode_cursor(rows[-1], sort) if len(rows) == limit else None
    return EpisodePage(items=[_out(r, tags.get(r.id), flags.get(r.id)) for r in rows],
                       total=total, limit=limit, offset=offset, next_cursor=following)


def load_episode(tx: Transaction, episode_id: str, principal: Principal) -> EpisodeRow:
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

    def query() -> tuple[EpisodeRow, list[ControlSegment], list[str], list[str], list[str]]:
        with database.read() as tx:
            row = load_episode(tx, episode_id, principal)
            return row, list_control_segments(tx, row.id), \
                episode_tags(tx, [row.id]).get(row.id, []), \
                episode_flags(tx, [row.id]).get(row.id, []), \
                [str(i) for i in rewound_successors(tx, row.id)]

    row, segments, tags, flags, successors = await asyncio.to_thread(query)
    out = [ControlSegmentOut(ordinal=s.ordinal, source=s.source, arm_source=s.arm_source,
                             hand_source=s.hand_source, trigger=s.trigger,
                             start_step=s.start_step, end_step=s.end_step,
                             start_sim_time=s.start_sim_time, end_sim_time=s.end_sim_time,
                             policy_version_id=s.policy_version_id)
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
    return EpisodeDetail(**_out(row, tags, flags).model_dump(), control_segments=out,
                         steps_by_source=by_source, steps_by_part=by_part,
                         rewound_to=successors)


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
            row = load_episode(tx, episode_id, principal)
            return list_events(tx, episode_id=row.id, kind=kind)

    events = await asyncio.to_thread(query)
    page = events[offset:offset + limit]
    return EventPage(items=[EventOut(kind=e.kind, step=e.step, sim_time=e.sim_time,
                                     occurred_at=e.occurred_at, payload=dict(e.payload))
                            for e in page],
                     total=len(events), limit=limit, offset=offset)
