"""The REST side in-process (the app factory's app, its lifespan, no sockets): what comes before
what, and the bad-key limit per client address."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import TypeVar

import httpx

from server.app import create_app
from server.auth.startup import admin_key_path
from server.settings import TandemSettings

T = TypeVar("T")
Client = Callable[[str], httpx.AsyncClient]


def with_app(tmp_path: Path, scenario: Callable[[Client, str], Awaitable[T]], **settings: object
             ) -> T:
    """Run ``scenario(client_for_address, admin_key)`` against a started app."""
    app = create_app(TandemSettings(data_dir=tmp_path, **settings))  # type: ignore[arg-type]

    def client(address: str) -> httpx.AsyncClient:
        transport = httpx.ASGITransport(app=app, client=(address, 40000))
        return httpx.AsyncClient(transport=transport, base_url="http://testserver")

    async def run() -> T:
        async with app.router.lifespan_context(app):
            return await scenario(client, admin_key_path(tmp_path).read_text().strip())

    return asyncio.run(run())


def bearer(key: str) -> dict[str, str]:
    return {"Authorization": f"Bearer {key}"}


def test_past_the_limit_an_address_gets_429_even_with_a_good_key(tmp_path: Path) -> None:
    async def scenario(client: Client, admin: str) -> None:
        async with client("10.0.0.1") as guesser, client("10.0.0.2") as other, \
                client("10.0.0.3") as keyless:
            for guess in ("Bearer nope", "Basic YWxhZGRpbg==", f"Bearer {admin[:-1]}x"):
                assert (await guesser.get("/api/v1/me", headers={"Authorization": guess})
                        ).status_code == 401
            refused = await guesser.get("/api/v1/me", headers=bearer(admin))
            assert refused.status_code == 429
            assert 0 < int(refused.headers["retry-after"]) <= 60
            assert set(refused.json()) == {"detail", "errors"}
            assert "too many bad API keys" in refused.json()["detail"]
            assert (await other.get("/api/v1/me", headers=bearer(admin))).status_code == 200
            for _ in range(10):  # no key is no guess: never counted
                assert (await keyless.get("/api/v1/sessions")).status_code == 401
            assert (await keyless.get("/api/v1/me", headers=bearer(admin))).status_code == 200

    with_app(tmp_path, scenario, auth_failures_per_minute=3)


def test_the_key_comes_first_then_the_role_then_the_input(tmp_path: Path) -> None:
    async def scenario(client: Client, admin: str) -> None:
        async with client("127.0.0.1") as api:
            trainer = (await api.post("/api/v1/keys", headers=bearer(admin),
                                      json={"name": "trent", "role": "trainer"})).json()["key"]
            # An unknown path under /api/ is the key's business first.
            assert (await api.get("/api/v1/nothing")).status_code == 401
            assert (await api.get("/api/v1/nothing", headers=bearer(admin))).status_code == 404
            # A body that is not even JSON: 401 without a key (the middleware runs first).
            broken = await api.post("/api/v1/sessions", content=b"{", headers={
                "Content-Type": "application/json"})
            assert broken.status_code == 401
            assert broken.headers["www-authenticate"] == 'Bearer realm="tandem"'
            # A wrong role before a malformed id, a bad query or an unknown resource.
            for method, path in (("POST", "/api/v1/sessions/nope/start"),
                                 ("GET", "/api/v1/keys?include_revoked=maybe"),
                                 ("DELETE", "/api/v1/keys/00000000-0000-4000-8000-000000000000")):
                answer = await api.request(method, path, headers=bearer(trainer))
                assert answer.status_code == 403, (method, path, answer.text)
                assert "needs an admin" in answer.json()["detail"] or "operator" in \
                    answer.json()["detail"]
            bad = await api.get("/api/v1/me", headers={"Authorization": "Bearer x y"})
            assert bad.status_code == 401 and "invalid_token" in bad.headers["www-authenticate"]
            lower = await api.get("/api/v1/me", headers={"Authorization": f"bearer {trainer}"})
            assert lower.json()["role"] == "trainer"  # the scheme is case-insensitive

    with_app(tmp_path, scenario)


def test_public_paths_ignore_whatever_authorization_comes(tmp_path: Path) -> None:
    async def scenario(client: Client, admin: str) -> None:
        async with client("127.0.0.1") as api:
            for path in ("/healthz", "/openapi.json", "/web/", "/web/hand_layouts.json"):
                for headers in ({}, {"Authorization": "Bearer garbage"}):
                    assert (await api.get(path, headers=headers)).status_code == 200, path

    with_app(tmp_path, scenario)
