"""One error shape for every REST error, and the handlers that produce it.

Every 4xx and 5xx answer of the app is an `ErrorBody`: ``{"detail": str, "errors": [...]}``.
``detail`` is for people (for a 422, the invalid inputs' messages joined); ``errors`` lists the
invalid inputs of a 422 (``loc``, ``msg``, ``type``, as pydantic names them) and is empty for
every other status. The handlers below turn each way an error can leave a route into it:

- `fastapi.exceptions.RequestValidationError` (query, path and body validation, and `invalid`
  for the checks a route makes itself) -> 422;
- `starlette.exceptions.HTTPException` (unknown paths, wrong methods, ``HTTPException`` raised
  in a route) -> its status; a 405 lists every method of the path in ``Allow``, and ``OPTIONS``
  on a known path answers 204 with that ``Allow``;
- `server.errors.ServerError` subclasses -> `STATUS_CODES`;
- `storage.errors.InvalidValueError` / `NotFoundError` escaping a route -> 422 / 404;
- anything else -> 500 (the traceback is still logged).

Routes declare what they can answer with ``responses=error_responses(404, 409, 422)`` so that
`/openapi.json` describes every status with this one schema (a declared 422 also keeps FastAPI
from publishing its own ``HTTPValidationError``, whose shape these bodies do not have).
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Sequence
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match

from server.errors import (
    CapacityExceeded,
    InvalidSessionState,
    ServerError,
    SessionNotFound,
    WorkerFailed,
    WorkerStartTimeout,
)
from server.worker.assist.loading import PolicyUnavailable
from storage.errors import InvalidValueError, NotFoundError

log = logging.getLogger(__name__)


class ErrorItem(BaseModel):
    """One invalid input of a 422."""

    loc: list[str | int] = Field(
        description="Where: the location (`path`, `query`, `body`) then the parameter or field "
                    "names and list indexes, e.g. `[\"query\", \"limit\"]`.")
    msg: str = Field(description="What is wrong with it, and what would be valid.")
    type: str = Field(description="Machine-readable kind: pydantic's error type (`missing`, "
                                  "`literal_error`, `less_than_equal`, `string_pattern_mismatch`, "
                                  "`value_error`, `json_invalid`, ...).")


class ErrorBody(BaseModel):
    """The body of every 4xx and 5xx answer of the REST API."""

    detail: str = Field(description="Human-readable account of the error (for a 422 the "
                                    "messages of `errors`, joined).")
    errors: list[ErrorItem] = Field(description="422: one entry per invalid input. Every other "
                                                "status: empty.")


STATUS_CODES: dict[type[ServerError], int] = {
    SessionNotFound: 404,
    InvalidSessionState: 409,
    WorkerFailed: 409,
    CapacityExceeded: 503,
    PolicyUnavailable: 503,
    WorkerStartTimeout: 504,
}

DESCRIPTIONS: dict[int, str] = {
    400: "The body could not be read (not UTF-8, or a malformed form).",
    401: "No API key, a malformed one, an unknown one or a revoked one "
         "(`Authorization: Bearer <key>`).",
    403: "The key's role may not do this (docs/security.md).",
    404: "No such resource.",
    409: "The resource is not in a state that allows this.",
    422: "Invalid input: `errors` names each invalid parameter or field.",
    429: "Too many bad API keys from this address: wait `Retry-After` seconds.",
    503: "Temporarily unavailable.",
    504: "Timed out.",
}


HEADERS: dict[int, dict[str, Any]] = {
    401: {"WWW-Authenticate": {"description": "`Bearer realm=\"tandem\"` (RFC 6750)",
                               "schema": {"type": "string"}}},
    429: {"Retry-After": {"description": "Seconds to wait.", "schema": {"type": "string"}}},
}
"""The headers an error status always carries."""


def error_responses(*codes: int | tuple[int, str]) -> dict[int | str, dict[str, Any]]:
    """OpenAPI ``responses`` for these error statuses, each an `ErrorBody`; a ``(code, text)``
    pair gives the status a route-specific description."""
    out: dict[int | str, dict[str, Any]] = {}
    for entry in codes:
        code, text = entry if isinstance(entry, tuple) else (entry, DESCRIPTIONS[entry])
        out[code] = {"model": ErrorBody, "description": text}
        if code in HEADERS:
            out[code]["headers"] = HEADERS[code]
    return out


def invalid(loc: Sequence[str | int], msg: str, kind: str = "value_error"
            ) -> RequestValidationError:
    """A 422 for a check a route makes itself, in the same shape as FastAPI's own."""
    return RequestValidationError([{"loc": tuple(loc), "msg": msg, "type": kind}])


def _body(detail: str, errors: Iterable[dict[str, Any]] = ()) -> dict[str, Any]:
    return ErrorBody(detail=detail, errors=[ErrorItem(**e) for e in errors]).model_dump()


def _items(exc: RequestValidationError) -> list[dict[str, Any]]:
    return [{"loc": [p if isinstance(p, int) else str(p) for p in e.get("loc", ())],
             "msg": str(e.get("msg", "invalid")), "type": str(e.get("type", "value_error"))}
            for e in exc.errors()]


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    items = _items(exc)
    detail = "; ".join(f"{'.'.join(str(p) for p in e['loc'])}: {e['msg']}" if e["loc"]
                       else e["msg"] for e in items) or "invalid request"
    return JSONResponse(_body(detail, items), status_code=422)


METHODS = ("DELETE", "GET", "HEAD", "PATCH", "POST", "PUT")


def allowed_methods(request: Request) -> list[str]:
    """Every method some route of the app answers at this request's path, and OPTIONS; empty
    when none does. (GET and POST of one path are separate routes, and Starlette's own
    ``Allow`` names only the first one it tried: each method is routed here instead.)"""
    routes = request.app.router.routes
    allowed = [method for method in METHODS
               if any(route.matches({**request.scope, "method": method})[0] is Match.FULL
                      for route in routes)]
    return sorted([*allowed, "OPTIONS"]) if allowed else []


async def _http_error(request: Request, exc: Exception) -> Response:
    assert isinstance(exc, StarletteHTTPException)
    headers = dict(exc.headers or {})
    if exc.status_code == 405:
        allow = allowed_methods(request)
        if allow:
            headers["Allow"] = ", ".join(allow)
            if request.method == "OPTIONS":
                return Response(status_code=204, headers=headers)
    detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
    return JSONResponse(_body(detail), status_code=exc.status_code, headers=headers or None)


def _status_for(exc: ServerError) -> int:
    for kind in type(exc).__mro__:
        if kind in STATUS_CODES:
            return STATUS_CODES[kind]
    return 500


async def _server_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ServerError)
    status = _status_for(exc)
    if status == 500:
        log.error("unmapped server error on %s %s", request.method, request.url.path,
                  exc_info=exc)
    return JSONResponse(_body(str(exc)), status_code=status)


async def _invalid_value(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse(_body(str(exc)), status_code=422)


async def _not_found(request: Request, exc: Exception) -> JSONResponse:
    return JSONResponse(_body(str(exc)), status_code=404)


async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
    # Starlette's ServerErrorMiddleware calls this, then re-raises: the traceback is logged.
    return JSONResponse(_body("internal server error"), status_code=500)


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(ServerError, _server_error)
    app.add_exception_handler(InvalidValueError, _invalid_value)
    app.add_exception_handler(NotFoundError, _not_found)
    app.add_exception_handler(Exception, _unexpected)
