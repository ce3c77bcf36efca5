"""Liveness: answers as long as the event loop runs (workers may crash; the server stays up)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter
from pydantic import BaseModel, Field

from server.api.deps import ManagerDep

router = APIRouter(tags=["health"])


class Health(BaseModel):
    status: Literal["ok"]
    live_sessions: int = Field(ge=0, description="Sessions of this run that are not over.")


@router.get("/healthz", response_model=Health)
async def healthz(manager: ManagerDep) -> Health:
    return Health(status="ok", live_sessions=manager.live_count)
