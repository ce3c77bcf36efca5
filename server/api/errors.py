"""`ServerError` subclasses -> HTTP status codes, with the error's message as ``detail``."""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from server.errors import (
    CapacityExceeded,
    InvalidSessionState,
    ServerError,
    SessionNotFound,
    WorkerFailed,
    WorkerStartTimeout,
)
from server.worker.assist.loading import PolicyUnavailable

STATUS_CODES: dict[type[ServerError], int] = {
    SessionNotFound: 404,
    InvalidSessionState: 409,
    WorkerFailed: 409,
    CapacityExceeded: 503,
    PolicyUnavailable: 503,
    WorkerStartTimeout: 504,
}


def _status_for(exc: ServerError) -> int:
    for kind in type(exc).__mro__:
        if kind in STATUS_CODES:
            return STATUS_CODES[kind]
    return 500


async def _server_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ServerError)
    return JSONResponse({"detail": str(exc)}, status_code=_status_for(exc))


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(ServerError, _server_error)
