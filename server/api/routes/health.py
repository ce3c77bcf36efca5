"""Liveness: answers as long as the event loop runs (workers may crash; the server stays up)."""

from __future__ import annotations

from fastapi import APIRouter

from server.api.deps import ManagerDep

router = APIRouter(tags=["health"])


@router.get("/healthz")
async def healthz(manager: ManagerDep) -> dict[str, object]:
    return {"status": "ok", "live_sessions": manager.live_count}
