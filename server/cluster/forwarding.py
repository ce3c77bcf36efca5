"""A control call for a session another server runs is forwarded to that server.

A session lives in a worker process of the server that created it (``sessions.server_id``);
any server answers REST reads from the shared index, but start, pause, reset, rewind and end
must reach the owner. A server that receives one for a session it does not run looks the owner
up in the index and

- forwards the request (method, path, body, the caller's ``Authorization``) to the owner's
  public URL and relays the answer, marked ``X-Tandem-Forwarded-By``; the owner authenticates
  and authorizes it again (the servers share the keys and the secret);
- answers 409 with the reason when the owner's lease has run out (the owner is gone: its
  sessions are, or are about to be, ``interrupted``) or it cannot be reached.

A request that already carries ``X-Tandem-Forwarded-By`` is never forwarded again, so two
servers that disagree about an owner answer instead of bouncing it between them. A pure ASGI
middleware, inside the API-key middleware: an unauthenticated call is refused before anything
is forwarded.
"""

from __future__ import annotations

import asyncio
import re
import uuid
from collections.abc import Callable

import httpx
from starlette.datastructures import Headers
from starlette.responses import JSONResponse, Response
from starlette.types import ASGIApp, Receive, Scope, Send

from server.api.errors import ErrorBody
from storage.db import Database, get_server, lease_alive
from storage.db.models import CollectionSession

FORWARDED_BY = "x-tandem-forwarded-by"
CONTROL_PATH = re.compile(r"^/api/v1/sessions/(?P<id>[^/]+)/(start|pause|reset|rewind|end)$")
FORWARD_TIMEOUT_S = 120.0
"""A start may wait for the owner's worker to come up (`worker_start_timeout_s`)."""
_PASSED_HEADERS = ("authorization", "content-type", "accept")


def _error(status: int, detail: str) -> JSONResponse:
    return JSONResponse(ErrorBody(detail=detail, errors=[]).model_dump(), status_code=status)


class ForwardingMiddleware:
    def __init__(self, app: ASGIApp, *, local: Callable[[str], bool],
                 database: Callable[[], Database | None], server_id: Callable[[], str | None]
                 ) -> None:
        self.app = app
        self._local = local
        self._database = database
        self._server_id = server_id

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope["method"] != "POST":
            await self.app(scope, receive, send)
            return
        match = CONTROL_PATH.match(scope["path"])
        headers = Headers(scope=scope)
        me, database = self._server_id(), self._database()
        if (match is None or FORWARDED_BY in headers or me is None or database is None
                or self._local(match["id"])):
            await self.app(scope, receive, send)
            return
        owner = await asyncio.to_thread(_owner, database, match["id"])
        if owner is None or owner[0] == me:
            await self.app(scope, receive, send)  # unknown, or ours and over: the route answers
            return
        owner_id, owner_url, alive = owner
        if not alive or owner_url is None:
            response: Response = _error(409, f"session {match['id']} runs on server {owner_id}, "
                                             "which is gone (its lease expired): the session is "
                                             "being marked interrupted")
        else:
            body = await _read_body(receive)
            response = await _forward(owner_id, owner_url, scope, headers, body, me)
        await response(scope, receive, send)


def elsewhere(database: Database | None, me: str | None, session_id: str) -> str | None:
    """Why an operator connecting HERE for ``session_id`` must go elsewhere: the session runs on
    another server (its WebSocket URL), or ran on one that is gone. None: not another
    server's session (blocking: run it off the event loop)."""
    from server.api.routes.sessions import operator_path  # the one definition of the path
    from server.cluster.identity import websocket_base

    if database is None:
        return None
    owner = _owner(database, session_id)
    if owner is None or owner[0] == me:
        return None
    owner_id, owner_url, alive = owner
    if not alive or owner_url is None:
        return f"session {session_id} ran on server {owner_id}, which is gone"
    return (f"session {session_id} runs on server {owner_id}: connect to "
            f"{websocket_base(owner_url)}{operator_path(session_id)}")


def _owner(database: Database, session_id: str) -> tuple[str, str | None, bool] | None:
    try:
        key = uuid.UUID(session_id)
    except ValueError:
        return None
    with database.read() as tx:
        row = tx.get(CollectionSession, key)
        if row is None or row.server_id is None:
            return None
        server = get_server(tx, row.server_id)
        if server is None:
            return row.server_id, None, False
        return row.server_id, server.public_url, lease_alive(server)


async def _read_body(receive: Receive) -> bytes:
    chunks = []
    while True:
        message = await receive()
        chunks.append(message.get("body", b""))
        if not message.get("more_body"):
            return b"".join(chunks)


async def _forward(owner_id: str, owner_url: str, scope: Scope, headers: Headers, body: bytes,
                   me: str) -> Response:
    query = scope.get("query_string", b"").decode()
    url = f"{owner_url}{scope['path']}" + (f"?{query}" if query else "")
    sent = {name: headers[name] for name in _PASSED_HEADERS if name in headers}
    sent[FORWARDED_BY] = me
    try:
        async with httpx.AsyncClient(timeout=FORWARD_TIMEOUT_S, trust_env=False) as client:
            answer = await client.post(url, content=body, headers=sent)
    except httpx.HTTPError as exc:
        return _error(409, f"session runs on server {owner_id} at {owner_url}, which did not "
                           f"answer: {type(exc).__name__}")
    relayed = {"content-type": answer.headers.get("content-type", "application/json"),
               FORWARDED_BY: me}
    return Response(answer.content, status_code=answer.status_code, headers=relayed)
