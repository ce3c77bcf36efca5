"""``/api/v1/live``: every session this server runs right now, as the dashboard shows it.

Who has control (the latest state's source and trigger), the switcher's probability, the
input's latency and age, and loop health (the worker's latest loop report: tick times,
overruns, latency percentiles). Read from memory on the event loop: no database, no worker
round trip, so a dashboard may poll it every second.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, Field

from protocol.vocabulary import SessionStatus
from server.api.deps import ManagerDep
from server.auth.dependencies import Reader
from server.sessions.manager import SessionQuery

router = APIRouter(prefix="/live", tags=["dashboard"])


class LiveSessionOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    operator: str | None
    task: str
    robot: str
    mode: str
    status: SessionStatus
    created_at: datetime
    operator_connected: bool
    episode: int | None = Field(description="The running episode's index.")
    step: int | None = Field(description="The latest state's step (null while no operator is "
                                         "connected: the worker then sends no state).")
    control_source: str | None = Field(description="Who holds the robot now.")
    control_trigger: str | None
    switch_prob: float | None = Field(description="The switcher's latest probability "
                                                  "(assisted modes).")
    latency_ms: float | None = Field(description="Server receive to actuation of the input "
                                                 "applied at the latest step.")
    input_age_ms: float | None
    loop_overruns: int | None
    loop: dict[str, Any] | None = Field(description="The worker's latest loop report (once a "
                                                    "second).")


class LivePage(BaseModel):
    items: list[LiveSessionOut]


@router.get("", response_model=LivePage)
async def live_sessions(principal: Reader, manager: ManagerDep) -> LivePage:
    """The live sessions of this server, newest first."""
    items = []
    for session in manager.matching(SessionQuery()):
        if not session.live:
            continue
        state, report, current = session.latest_state, session.loop_report, \
            session.current_episode
        # The state comes only while an operator is connected; control changes always do.
        control = (str(state.control.source), state.control.trigger) if state is not None \
            else session.latest_control
        items.append(LiveSessionOut(
            id=session.id, operator=session.operator, task=session.task, robot=session.robot,
            mode=session.mode, status=session.status, created_at=session.created_at,
            operator_connected=session.seat.connection is not None,
            episode=current.index if current is not None and current.status == "running"
            else None,
            step=state.step if state else None,
            control_source=control[0] if control else None,
            control_trigger=control[1] if control else None,
            switch_prob=state.switch_prob if state else None,
            latency_ms=state.timing.latency_ms if state else None,
            input_age_ms=state.timing.input_age_ms if state else None,
            loop_overruns=state.timing.loop_overruns if state else None,
            loop=vars(report) if report is not None else None))
    return LivePage(items=items)
