"""``/api/v1/episodes/{id}/review`` and ``.../spans``: reviewers' tags, note, failure reason
and marked step spans, and the automatic quality flags beside them.

Trainers and admins write (`Reader`); anyone who may read the episode reads its review (an
operator key: its own operator's episodes; someone else's is 404 as the episode is). ``PUT``
replaces the review: the tags sent are the episode's tags from then on (``exclude`` among
them keeps the episode out of exports and dataset freezes by default).
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, Path, status
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import DatabaseDep
from server.api.errors import error_responses
from server.api.params import UUID_PATTERN, EpisodeId
from server.api.routes.episodes import load_episode
from server.auth.dependencies import AnyRole, Reader
from storage.db import (
    EpisodeSpan,
    Review,
    add_span,
    delete_span,
    get_quality,
    get_review,
    set_review,
)
from storage.db.review import MAX_NOTE_LENGTH, MAX_TAGS
from storage.db.review_models import REASON_LENGTH

router = APIRouter(prefix="/episodes", tags=["review"])
NOT_FOUND = (404, "No episode with this id (that this key may see).")
TAG = r"^[a-z0-9][a-z0-9_.:-]{0,63}$"
Tag = Annotated[str, Field(pattern=TAG, min_length=1, max_length=64)]
SpanId = Annotated[str, Path(description="Span id, as the review lists it (a UUID).",
                             pattern=UUID_PATTERN)]


class ReviewIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    tags: list[Tag] = Field(default_factory=list, max_length=MAX_TAGS, description=(
        "The episode's tags from now on (a-z, 0-9, `_.:-`); `exclude` keeps it out of "
        "selections by default."))
    note: str | None = Field(None, max_length=MAX_NOTE_LENGTH, pattern=r"^[^\x00]*$")
    failure_reason: str | None = Field(None, max_length=REASON_LENGTH, pattern=r"^[^\x00]*$",
                                       description="Why it failed, in the reviewer's words "
                                                   "(blank: none).")


class SpanIn(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    start_step: int = Field(ge=0, le=2**31 - 1)
    end_step: int = Field(ge=1, le=2**31 - 1, description="Exclusive; after `start_step`, "
                                                          "within the episode's steps.")
    label: Tag
    note: str | None = Field(None, max_length=MAX_NOTE_LENGTH, pattern=r"^[^\x00]*$")


class SpanOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    start_step: int
    end_step: int
    label: str
    note: str | None
    created_by: str | None
    created_at: datetime


class QualityFlagOut(BaseModel):
    flag: str = Field(description="motionless | jerky | input_gap | loop_overrun")
    occurrences: int = Field(description="Separate stretches of steps.")
    steps: int
    first_step: int
    worst: float = Field(description="Seconds still, the largest action jump, the longest "
                                     "input gap (s), the longest step interval (s).")


class ReviewOut(BaseModel):
    episode_id: str = Field(json_schema_extra={"format": "uuid"})
    tags: list[str]
    excluded: bool
    note: str | None
    failure_reason: str | None
    updated_by: str | None
    updated_at: datetime | None
    spans: list[SpanOut]
    quality_flags: list[QualityFlagOut]
    quality_stats: dict[str, Any] | None = Field(
        description="What the flags were computed from (null: not computed, e.g. the "
                    "recording has not closed).")
    quality_thresholds: dict[str, Any] | None


def _span(span: EpisodeSpan) -> SpanOut:
    return SpanOut(id=str(span.id), start_step=span.start_step, end_step=span.end_step,
                   label=span.label, note=span.note, created_by=span.created_by,
                   created_at=span.created_at)


def _review_out(tx: Any, review: Review) -> ReviewOut:
    quality, flags = get_quality(tx, review.episode_id)
    return ReviewOut(
        episode_id=str(review.episode_id), tags=review.tags, excluded="exclude" in review.tags,
        note=review.note, failure_reason=review.failure_reason, updated_by=review.updated_by,
        updated_at=review.updated_at, spans=[_span(s) for s in review.spans],
        quality_flags=[QualityFlagOut(flag=f.flag, occurrences=f.occurrences, steps=f.steps,
                                      first_step=f.first_step, worst=f.worst) for f in flags],
        quality_stats=dict(quality.stats) if quality else None,
        quality_thresholds=dict(quality.thresholds) if quality else None)


@router.get("/{episode_id}/review", response_model=ReviewOut,
            responses=error_responses(NOT_FOUND, 422))
async def read_review(principal: AnyRole, episode_id: EpisodeId, database: DatabaseDep
                      ) -> ReviewOut:
    """The episode's tags, note, failure reason, spans and quality flags."""

    def query() -> ReviewOut:
        with database.read() as tx:
            row = load_episode(tx, episode_id, principal)
            return _review_out(tx, get_review(tx, row.id))

    return await asyncio.to_thread(query)


@router.put("/{episode_id}/review", response_model=ReviewOut,
            responses=error_responses(400, NOT_FOUND, 422))
async def write_review(principal: Reader, episode_id: EpisodeId, body: ReviewIn,
                       database: DatabaseDep) -> ReviewOut:
    """Replace the episode's tags, note and failure reason (spans and flags stay)."""

    def write() -> ReviewOut:
        with database.transaction() as tx:
            row = load_episode(tx, episode_id, principal)
            review = set_review(tx, row.id, tags=body.tags, note=body.note,
                                failure_reason=body.failure_reason, by=principal.name)
            return _review_out(tx, review)

    return await asyncio.to_thread(write)


@router.post("/{episode_id}/spans", response_model=SpanOut, status_code=status.HTTP_201_CREATED,
             responses=error_responses(400, NOT_FOUND, 422))
async def mark_span(principal: Reader, episode_id: EpisodeId, body: SpanIn,
                    database: DatabaseDep) -> SpanOut:
    """Mark steps ``[start_step, end_step)`` with a label (and a note)."""

    def write() -> SpanOut:
        with database.transaction() as tx:
            row = load_episode(tx, episode_id, principal)
            return _span(add_span(tx, row.id, start_step=body.start_step,
                                  end_step=body.end_step, label=body.label, note=body.note,
                                  by=principal.name))

    return await asyncio.to_thread(write)


@router.delete("/{episode_id}/spans/{span_id}", status_code=status.HTTP_204_NO_CONTENT,
               responses=error_responses((404, "No such episode, or no such span on it."),
                                         422))
async def remove_span(principal: Reader, episode_id: EpisodeId, span_id: SpanId,
                      database: DatabaseDep) -> None:
    """Remove a marked span."""

    def write() -> None:
        with database.transaction() as tx:
            row = load_episode(tx, episode_id, principal)
            delete_span(tx, row.id, span_id)

    await asyncio.to_thread(write)
