"""``/api/v1/calibrations``: operator <-> robot calibration saved per operator and device.

``GET /api/v1/calibrations?operator=&device_kind=&device_model=`` answers the saved calibration
(404 when there is none: the client then starts from the identity and may save one);
``PUT /api/v1/calibrations`` creates or replaces it. The bridges and the browser page call these
at start and after a calibration step (see `clients.controller_bridge.calibration`).
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel, ConfigDict, Field
from starlette.requests import HTTPConnection

from server.api.errors import error_responses
from server.api.params import KIND_PATTERN, NAME_PATTERN
from server.auth.dependencies import AnyRole, Driver, auth_responses
from server.auth.principal import Principal
from storage.db import Database, get_calibration, save_calibration
from storage.db.calibration import SCALE_RANGE, CalibrationRecord
from storage.errors import InvalidValueError, NotFoundError

router = APIRouter(prefix="/calibrations", tags=["calibrations"], responses=auth_responses())


def _own(principal: Principal, operator: str) -> None:
    """An operator key reads and writes its own operator's calibrations only (403: the name is
    the caller's own input, so refusing it tells nothing about what exists)."""
    if not principal.owns(operator):
        raise HTTPException(403, f"key {principal.name!r} may use its own calibrations only, "
                                 f"not those of {operator!r}")


class CalibrationIn(BaseModel):
    model_config = ConfigDict(extra="forbid")

    operator: str = Field(min_length=1, max_length=128, pattern=NAME_PATTERN)
    device_kind: str = Field(min_length=1, max_length=64, pattern=KIND_PATTERN,
                             description="DeviceInfo.kind: vr_hand, controller, keyboard, ...")
    device_model: str = Field("", max_length=128, description="DeviceInfo.model")
    rotation: list[float] = Field(min_length=9, max_length=9,
                                  description="Row-major 3x3 applied to tracking-frame poses: "
                                              "a proper rotation (orthonormal, determinant +1).")
    scale: float = Field(ge=SCALE_RANGE[0], le=SCALE_RANGE[1],
                         description="Motion scale applied with the rotation.")
    offsets: dict[str, Any] = Field(default_factory=dict,
                                    description="Per-device values (bias, dead zone, offsets).")


class CalibrationOut(CalibrationIn):
    updated_at: datetime


def _out(record: CalibrationRecord) -> CalibrationOut:
    return CalibrationOut(operator=record.operator, device_kind=record.device_kind,
                          device_model=record.device_model, rotation=list(record.rotation),
                          scale=record.scale, offsets=record.offsets,
                          updated_at=record.updated_at)


def calibration_database(connection: HTTPConnection) -> Database:
    """The server's database: the session journal's when it has one, else opened once here."""
    state = connection.app.state
    database = getattr(state, "calibration_database", None)
    if database is None:
        journal = getattr(getattr(state, "manager", None), "journal", None)
        database = getattr(journal, "db", None)
        if database is None:
            database = Database.open(connection.app.state.settings.database_url)
        state.calibration_database = database
    return database


@router.get("", response_model=CalibrationOut,
            responses=error_responses((404, "No calibration saved for this operator and device."),
                                      422))
async def read_calibration(
    principal: AnyRole,
    connection: HTTPConnection,
    operator: Annotated[str, Query(min_length=1, max_length=128, pattern=NAME_PATTERN)],
    device_kind: Annotated[str, Query(min_length=1, max_length=64, pattern=KIND_PATTERN)],
    device_model: Annotated[str, Query(max_length=128)] = "",
) -> CalibrationOut:
    _own(principal, operator)
    database = calibration_database(connection)

    def read() -> CalibrationRecord:
        with database.read() as tx:
            return get_calibration(tx, operator=operator, device_kind=device_kind,
                                   device_model=device_model)

    try:
        return _out(await asyncio.to_thread(read))
    except NotFoundError as exc:
        raise HTTPException(404, str(exc)) from None
    except InvalidValueError as exc:
        raise HTTPException(422, str(exc)) from None


@router.put("", response_model=CalibrationOut, responses=error_responses(400, 422))
async def write_calibration(principal: Driver, connection: HTTPConnection, body: CalibrationIn
                            ) -> CalibrationOut:
    _own(principal, body.operator)
    database = calibration_database(connection)

    def write() -> CalibrationRecord:
        with database.transaction() as tx:
            return save_calibration(tx, operator=body.operator, device_kind=body.device_kind,
                                    device_model=body.device_model, rotation=body.rotation,
                                    scale=body.scale, offsets=body.offsets)

    try:
        return _out(await asyncio.to_thread(write))
    except InvalidValueError as exc:
        raise HTTPException(422, str(exc)) from None
