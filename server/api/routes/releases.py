"""``/api/v1/policies``: which version of each policy kind new episodes run, and changing it.

Trainers and admins: ``GET /policies/{kind}`` (the promoted version, whether it is pinned, and
its history: promotions, refusals with both sets of figures, pins, rollbacks) and
``POST /policies/{kind}/promote`` (a registered version) and ``POST /policies/{kind}/{action}``
with ``action`` one of ``pin`` (a version, default the promoted one: the gate then promotes
nothing), ``unpin``, ``rollback`` (to the version promoted before, or to ``version``). The
version is its id, ``kind@N`` or ``N``; one of another kind is a 404. Running sessions pick the
change up at their next episode.
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Any, Literal

from fastapi import APIRouter, HTTPException, Path
from pydantic import BaseModel, ConfigDict, Field

from server.api.deps import DatabaseDep
from server.api.errors import error_responses
from server.api.params import KIND_PATTERN
from server.auth.dependencies import Training
from server.policies.promotion import change_release, release_history, release_view
from storage.errors import ConflictError, InvalidStateError

router = APIRouter(tags=["policies"])

PolicyKind = Annotated[str, Path(pattern=KIND_PATTERN, max_length=64,
                                 description="A policy kind: task_pick_place, grasp, ...")]
Action = Literal["pin", "unpin", "rollback"]
VERSION_PATTERN = (r"^(?:shipped|[0-9]{1,9}|[a-z][a-z0-9_.:-]{0,63}@[0-9]{1,9}|"
                   r"[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-"
                   r"[0-9a-fA-F]{12})$")


class ReleaseEventOut(BaseModel):
    id: str
    kind: str
    action: str = Field(description="promoted | refused | pinned | unpinned | rolled_back")
    version: str = Field(description="`kind@N`, or `kind@shipped`.")
    previous: str = Field(description="What new episodes ran before.")
    actor: str | None
    reason: str | None
    figures: dict[str, Any] = Field(description="The gate's: both sides' per-seed outcomes.")
    job_id: str | None
    created_at: str


class ReleaseOut(BaseModel):
    kind: str
    promoted: str = Field(description="What new episodes run: `kind@N` or `kind@shipped`.")
    promoted_version_id: str | None
    pinned: bool
    updated_at: str | None


class ReleaseDetail(ReleaseOut):
    history: list[ReleaseEventOut] = Field(description="Newest first.")


class ReleaseChanged(ReleaseOut):
    event: ReleaseEventOut


class ReleaseChange(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    version: str | None = Field(None, pattern=VERSION_PATTERN,
                                description="Its id, `kind@N`, `N` or `shipped`. pin defaults "
                                            "to the promoted version, rollback to the one "
                                            "promoted before.")
    reason: str | None = Field(None, max_length=2000, description="Why, for the history.")


class Promotion(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    version: str = Field(pattern=VERSION_PATTERN.replace("shipped|", ""),
                         description="The registered version: its id, `kind@N` or `N`.")
    reason: str | None = Field(None, max_length=2000, description="Why, for the history.")


@router.get("/policies/{kind}", response_model=ReleaseDetail, responses=error_responses(422))
async def get_release(principal: Training, kind: PolicyKind,
                      database: DatabaseDep) -> ReleaseDetail:
    """What new episodes of `kind` run, and its history."""
    def read() -> dict[str, Any]:
        with database.read() as tx:
            view = release_view(tx, kind)
        return {**view, "history": release_history(database, kind)}

    return ReleaseDetail(**await asyncio.to_thread(read))


async def _change(database: Any, action: str, kind: str, version: str | None, actor: str,
                  reason: str | None) -> ReleaseChanged:
    try:
        done = await asyncio.to_thread(change_release, database, action, kind, version,
                                       actor=actor, reason=reason)
    except (InvalidStateError, ConflictError) as exc:
        raise HTTPException(409, str(exc)) from None
    return ReleaseChanged(**done)


@router.post("/policies/{kind}/promote", response_model=ReleaseChanged,
             responses=error_responses(400, (404, "No such version of this kind."),
                                       (409, "The kind is pinned."), 422))
async def promote(principal: Training, kind: PolicyKind, body: Promotion,
                  database: DatabaseDep) -> ReleaseChanged:
    """Make a registered version what new episodes run (a pinned kind refuses: 409)."""
    return await _change(database, "promote", kind, body.version, principal.name, body.reason)


@router.post("/policies/{kind}/{action}", response_model=ReleaseChanged,
             responses=error_responses(400, (404, "No such version of this kind."),
                                       (409, "Not pinned, or nothing to roll back to."), 422))
async def change(principal: Training, kind: PolicyKind, action: Action, database: DatabaseDep,
                 body: ReleaseChange | None = None) -> ReleaseChanged:
    """Pin, unpin or roll back; the release as it is now, with the event recorded."""
    request = body or ReleaseChange()
    return await _change(database, action, kind, request.version, principal.name,
                         request.reason)
