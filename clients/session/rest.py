"""A small async REST helper for the session lifecycle (``/api/v1/sessions``).

Only what an operator-side tool needs: create a session and get its join token, start, pause,
reset, end, list, detail. Answers are returned as the server's JSON (dicts), because the REST
schema belongs to the server (see its ``/openapi.json``); this helper only names the calls.
"""

from __future__ import annotations

import asyncio
from typing import Any, Self

import httpx

from clients.session.credentials import auth_headers
from clients.session.errors import RestError
from clients.session.urls import API_PREFIX, http_base
from protocol.vocabulary import FINAL_SESSION_STATUSES, SessionStatus


class SessionsApi:
    """REST calls against the server at ``base_url``. Use ``async with SessionsApi(url) as api``.

    ``api_key``: the API key sent as ``Authorization: Bearer`` (default: ``TANDEM_API_KEY``)."""

    def __init__(
        self, base_url: str, *, timeout_s: float = 30.0, api_key: str | None = None
    ) -> None:
        self._http = httpx.AsyncClient(
            base_url=http_base(base_url) + API_PREFIX,
            timeout=timeout_s,
            headers=auth_headers(api_key),
            trust_env=False,  # a local server must not be reached through an env proxy
        )

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def create_session(
        self,
        *,
        task: str,
        robot: str | None = None,
        mode: str = "teleop",
        operator: str | None = None,
        seed: int | None = None,
        **extra: Any,
    ) -> dict[str, Any]:
        """Create a session; the answer carries its ``id`` and the operator join ``token``."""
        body: dict[str, Any] = {"task": task, "mode": mode, **extra}
        if robot is not None:
            body["robot"] = robot
        if operator is not None:
            body["operator"] = operator
        if seed is not None:
            body["seed"] = seed
        return await self._call("POST", "/sessions", json=body)

    async def start(self, session_id: str) -> dict[str, Any]:
        return await self._call("POST", f"/sessions/{session_id}/start")

    async def pause(self, session_id: str) -> dict[str, Any]:
        return await self._call("POST", f"/sessions/{session_id}/pause")

    async def reset(self, session_id: str, *, seed: int | None = None) -> dict[str, Any]:
        """End the current episode and start the next (seeded ``seed``, default seed + index)."""
        return await self._call("POST", f"/sessions/{session_id}/reset", json={"seed": seed})

    async def rewind(self, session_id: str, seconds: float, *, episode: int | None = None
                     ) -> dict[str, Any]:
        """Go `seconds` back in the current episode (`episode`: the one meant, checked) and
        record again from there; the detail lists the new episode with its ``rewound_from``.
        A moment the session does not hold is a `RestError` (422) naming the valid range."""
        body: dict[str, Any] = {"seconds": seconds}
        if episode is not None:
            body["episode"] = episode
        return await self._call("POST", f"/sessions/{session_id}/rewind", json=body)

    async def end(self, session_id: str) -> dict[str, Any]:
        return await self._call("POST", f"/sessions/{session_id}/end")

    async def wait_until(
        self, session_id: str,
        statuses: tuple[str, ...] = (SessionStatus.READY, SessionStatus.RUNNING),
        *, timeout_s: float = 120.0, poll_s: float = 0.2,
    ) -> dict[str, Any]:
        """Poll the session until its status is one of ``statuses`` (a worker takes seconds to
        build its scene). Raises :class:`RestError` if it fails, ends or the time runs out."""
        loop = asyncio.get_running_loop()
        deadline = loop.time() + timeout_s
        while True:
            detail = await self.get(session_id)
            status = detail.get("status")
            if status in statuses:
                return detail
            if status in FINAL_SESSION_STATUSES:
                raise RestError(f"session {session_id} is {status}: {detail.get('failure')}")
            if loop.time() > deadline:
                raise RestError(f"session {session_id} still {status} after {timeout_s} s")
            await asyncio.sleep(poll_s)

    async def get(self, session_id: str) -> dict[str, Any]:
        return await self._call("GET", f"/sessions/{session_id}")

    async def list(self, **filters: Any) -> Any:
        params = {k: v for k, v in filters.items() if v is not None}
        return await self._call("GET", "/sessions", params=params)

    async def _call(self, method: str, path: str, **kwargs: Any) -> Any:
        try:
            response = await self._http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise RestError(f"{method} {path}: {type(exc).__name__}: {exc}") from None
        if response.is_success:
            if not response.content:
                return {}
            try:
                return response.json()
            except ValueError:
                raise RestError(
                    f"{method} {path}: answer is not JSON", response.status_code
                ) from None
        try:
            detail: Any = response.json().get("detail", response.text)
        except (ValueError, AttributeError):
            detail = response.text
        raise RestError(
            f"{method} {path} -> HTTP {response.status_code}: {detail}",
            response.status_code,
            detail,
        )


def session_credentials(created: dict[str, Any]) -> tuple[str, str]:
    """(session id, operator join token) from a create-session answer."""
    session_id, token = created.get("id"), created.get("operator_token")
    if not isinstance(session_id, str) or not isinstance(token, str):
        raise RestError(f"create-session answer lacks 'id' and 'operator_token': {sorted(created)}")
    return session_id, token
