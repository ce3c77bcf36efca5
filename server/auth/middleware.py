"""Every HTTP request under ``/api/`` says who is calling, before anything else looks at it.

A pure ASGI middleware rather than a route dependency, so that authentication comes first
whatever the route (FastAPI parses a JSON body before it solves dependencies) and so that a new
route under ``/api/`` is protected without anyone remembering to: an unknown path there is a 401
too, until the caller has a key (the API's shape is nobody else's business). The routes check
the role (`server.auth.dependencies`). Outside ``/api/`` (``/healthz``, the operator page and its
models, the OpenAPI document) nothing is asked; the operator WebSocket is not HTTP and keeps its
per-session token (`server.ws.operator`).

- no ``Authorization`` header: 401;
- the address is over its bad-key limit (`server.auth.limiter`): 429 with ``Retry-After``;
- not ``Bearer <key>``, an unknown key, a revoked one: 401, and one failure for the address;
- otherwise the `Principal` is put in the request's state (``request.state.principal``).

Every 401 carries ``WWW-Authenticate: Bearer`` and every answer here is an `ErrorBody`.
"""

from __future__ import annotations

import asyncio
from dataclasses import dataclass

from starlette.datastructures import Headers
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Receive, Scope, Send

from server.api.errors import ErrorBody
from server.auth.keyring import KeyRing, Verdict
from server.auth.limiter import FailureLimiter

PROTECTED_PREFIX = "/api/"
REALM = 'Bearer realm="tandem"'
_DETAILS = {
    Verdict.MALFORMED: "malformed API key: send 'Authorization: Bearer tandem_...'",
    Verdict.UNKNOWN: "unknown API key",
    Verdict.REVOKED: "this API key has been revoked",
}


@dataclass(frozen=True)
class AuthGate:
    """What the middleware needs, built at start-up (app.state.auth)."""

    keyring: KeyRing
    limiter: FailureLimiter


def _error(status: int, detail: str, headers: dict[str, str] | None = None) -> JSONResponse:
    return JSONResponse(ErrorBody(detail=detail, errors=[]).model_dump(), status_code=status,
                        headers=headers)


def unauthorized(detail: str, *, invalid: bool = False) -> JSONResponse:
    challenge = f'{REALM}, error="invalid_token"' if invalid else REALM
    return _error(401, detail, {"WWW-Authenticate": challenge})


def bearer_credentials(header: str) -> str | None:
    """The credentials of ``Bearer <credentials>``, or None for any other form."""
    scheme, _, credentials = header.strip().partition(" ")
    credentials = credentials.strip()
    if scheme.lower() != "bearer" or not credentials or " " in credentials:
        return None
    return credentials


class ApiKeyMiddleware:
    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or not scope["path"].startswith(PROTECTED_PREFIX):
            await self.app(scope, receive, send)
            return
        response = await self._check(scope)
        if response is not None:
            await response(scope, receive, send)
            return
        await self.app(scope, receive, send)

    async def _check(self, scope: Scope) -> JSONResponse | None:
        """None when the caller is known (its principal then in the scope's state)."""
        gate: AuthGate | None = getattr(scope["app"].state, "auth", None)
        if gate is None:
            return _error(503, "the server is starting")
        header = Headers(scope=scope).get("authorization")
        if header is None:
            return unauthorized("no API key: send 'Authorization: Bearer <key>'")
        client = scope.get("client")
        address = client[0] if client else "unknown"
        wait = gate.limiter.retry_after(address)
        if wait is not None:
            return _error(429, f"too many bad API keys from {address}; try again in {wait} s",
                          {"Retry-After": str(wait)})
        credentials = bearer_credentials(header)
        if credentials is None:
            gate.limiter.failed(address)
            return unauthorized(_DETAILS[Verdict.MALFORMED], invalid=True)
        verification = await asyncio.to_thread(gate.keyring.verify, credentials)
        if verification.principal is None:
            gate.limiter.failed(address)
            return unauthorized(_DETAILS[verification.verdict], invalid=True)
        scope.setdefault("state", {})["principal"] = verification.principal
        return None
