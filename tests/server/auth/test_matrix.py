"""The authorization matrix: every route of the app x every kind of caller, against the table in
docs/security.md ("What every route answers"), on the shared real `tandem serve`.

The routes come from the app factory, so a new route without a row in the table (or without a
request here that exercises it) fails `test_every_route_has_a_row_and_a_request`. The matrix
itself sends every cell's request, in the table's row order, and compares the whole answer
table at once: 100 % must match. Then: an operator's lists hold only its own; the session
records the key that created it; and no key, operator token or the server secret appears in
plain text in the server's log, its recordings or its database files.
"""

from __future__ import annotations

import asyncio
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx
import pytest
import websockets
from fastapi.routing import APIWebSocketRoute, iter_route_contexts
from starlette.routing import Route, WebSocketRoute

from protocol import Hello, encode
from server.app import create_app
from server.auth.secret import SECRET_FILE
from storage.db import Database, session_creator
from tests.server.live_server import LiveServer, api_client

DOC = Path(__file__).resolve().parents[3] / "docs" / "security.md"
COLUMNS = ("no key", "malformed key", "revoked key", "operator", "other operator", "trainer",
           "admin", "session token")
MALFORMED = "Bearer not-a-tandem-key"
IDENTITY = [1, 0, 0, 0, 1, 0, 0, 0, 1]
CALIBRATION = {"operator": "alice", "device_kind": "keyboard", "device_model": "matrix"}

RouteKey = tuple[str, str]


def app_routes() -> set[RouteKey]:
    """(method, path) of every route of the app, included routers flattened; ``WS`` for
    WebSockets (HEAD, which Starlette adds beside GET, is GET's)."""
    routes: set[RouteKey] = set()
    for context in iter_route_contexts(create_app().routes):
        route, path = context.original_route, str(context.path)
        if isinstance(route, APIWebSocketRoute | WebSocketRoute):
            routes.add(("WS", path))
        elif isinstance(route, Route):
            routes |= {(method, path) for method in context.methods or () if method != "HEAD"}
        else:  # a Mount or anything new: it must get a row too
            routes.add((type(route).__name__, path))
    return routes


def documented() -> dict[RouteKey, tuple[str, ...]]:
    """The table of docs/security.md, row by row, in its order."""
    text = DOC.read_text()
    block = text.split("<!-- authorization-matrix -->", 1)[1].split(
        "<!-- /authorization-matrix -->", 1)[0]
    lines = [line.strip() for line in block.strip().splitlines()]
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    assert tuple(header[1:]) == COLUMNS, header
    table: dict[RouteKey, tuple[str, ...]] = {}
    for line in lines[2:]:
        cells = [cell.strip() for cell in line.strip("|").split("|")]
        match = re.fullmatch(r"`(\w+) (\S+)`", cells[0])
        assert match is not None, line
        assert len(cells) == 1 + len(COLUMNS), line
        table[(match.group(1), match.group(2))] = tuple(cells[1:])
    return table


# --------------------------------------------------------------------------- the callers


@dataclass
class World:
    """Everything the cells' requests name: the callers' Authorization headers and alice's
    session, episode and calibration."""

    server: LiveServer
    admin: httpx.Client
    authorization: dict[str, str | None]
    keys: dict[str, str]  # every key this test made or used: for the plain-text search
    session: dict[str, Any]
    episode_id: str | None = None
    mesh_id: str = ""
    tokens: list[str] = field(default_factory=list)

    def headers(self, column: str) -> dict[str, str]:
        value = self.authorization[column]
        return {} if value is None else {"Authorization": value}

    def new_key(self, name: str, role: str) -> dict[str, Any]:
        created = self.admin.post("/api/v1/keys", json={"name": name, "role": role})
        assert created.status_code == 201, created.text
        body = created.json()
        self.keys[f"{name}-{body['id']}"] = body["key"]
        return body

    def episode(self) -> str:
        """alice's first episode, once the journal has indexed it."""
        deadline = time.monotonic() + 60
        while self.episode_id is None:
            page = self.admin.get("/api/v1/episodes",
                                  params={"session_id": self.session["id"]}).json()
            if page["items"]:
                self.episode_id = page["items"][-1]["id"]
            elif time.monotonic() > deadline:
                raise AssertionError(f"session {self.session['id']}: no episode indexed")
            else:
                time.sleep(0.2)
        return self.episode_id


@pytest.fixture(scope="module")
def world(live_server: LiveServer) -> Iterator[World]:
    with api_client(live_server, timeout=180) as admin:
        world = World(live_server, admin, {}, {"admin": live_server.api_key or ""}, {})
        keys = {column: world.new_key(name, role)["key"] for column, name, role in (
            ("operator", "alice", "operator"), ("other operator", "bob", "operator"),
            ("trainer", "trent", "trainer"), ("revoked key", "alice", "operator"))}
        revoked = admin.get("/api/v1/me", headers={"Authorization": f"Bearer "
                                                                    f"{keys['revoked key']}"})
        assert admin.delete(f"/api/v1/keys/{revoked.json()['key_id']}").status_code == 200
        created = httpx.post(f"{live_server.base_url}/api/v1/sessions", timeout=180,
                             json={"task": "pick_place", "seed": 5}, trust_env=False,
                             headers={"Authorization": f"Bearer {keys['operator']}"})
        assert created.status_code == 201, created.text
        world.session = created.json()
        world.tokens.append(world.session["operator_token"])
        world.authorization = {
            "no key": None, "malformed key": MALFORMED, "admin": f"Bearer {live_server.api_key}",
            "session token": f"Bearer {world.session['operator_token']}",
            **{column: f"Bearer {key}" for column, key in keys.items()},
        }
        model = admin.get("/web/api/robots/panda/model.json").json()
        world.mesh_id = next(v["mesh"] for link in model["links"] for v in link["visuals"]
                             if v.get("mesh"))
        try:
            yield world
        finally:
            admin.post(f"/api/v1/sessions/{world.session['id']}/end")


# --------------------------------------------------------------------------- the requests


@dataclass(frozen=True)
class Call:
    method: str
    path: str
    json: Any = None
    params: dict[str, str] | None = None


Request = Callable[[World, str], Call]


def fixed(method: str, path: str) -> Request:
    return lambda world, column: Call(method, path)


def alice(method: str, suffix: str = "") -> Request:
    return lambda world, column: Call(method, f"/api/v1/sessions/{world.session['id']}{suffix}")


def her_episode(suffix: str = "") -> Request:
    return lambda world, column: Call("GET", f"/api/v1/episodes/{world.episode()}{suffix}")


def her_review(method: str, suffix: str = "/review", json: Any = None) -> Request:
    return lambda world, column: Call(method, f"/api/v1/episodes/{world.episode()}{suffix}",
                                      json=json)


def delete_a_span(world: World, column: str) -> Call:
    span = world.admin.post(f"/api/v1/episodes/{world.episode()}/spans",
                            json={"start_step": 0, "end_step": 1, "label": f"by-{column}"[:64]
                                  .replace(" ", "-")})
    assert span.status_code == 201, span.text
    return Call("DELETE", f"/api/v1/episodes/{world.episode()}/spans/{span.json()['id']}")


_JOBS: dict[int, str] = {}
# A job per column that may queue one (one queued job per task: each its own task). The test
# server runs no scheduler (tests/server/conftest.py), so the jobs stay queued.
JOB_TASKS = {"trainer": "pick_place", "admin": "stack"}


def a_job(suffix: str = "") -> Request:
    """A queued job of the admin's (made once), for the job id rows."""
    def call(world: World, column: str) -> Call:
        if id(world) not in _JOBS:
            made = world.admin.post("/api/v1/retraining/jobs", json={"task": "insertion"})
            assert made.status_code == 201, made.text
            _JOBS[id(world)] = made.json()["id"]
        job = _JOBS[id(world)]
        return Call("POST" if suffix else "GET", f"/api/v1/retraining/jobs/{job}{suffix}")

    return call


def revoke_a_victim(world: World, column: str) -> Call:
    victim = world.new_key(f"victim-{column}", "operator")
    return Call("DELETE", f"/api/v1/keys/{victim['id']}")


REQUESTS: dict[RouteKey, Request] = {
    ("GET", "/healthz"): fixed("GET", "/healthz"),
    ("GET", "/openapi.json"): fixed("GET", "/openapi.json"),
    ("GET", "/docs"): fixed("GET", "/docs"),
    ("GET", "/docs/oauth2-redirect"): fixed("GET", "/docs/oauth2-redirect"),
    ("GET", "/redoc"): fixed("GET", "/redoc"),
    ("GET", "/web"): fixed("GET", "/web"),
    ("GET", "/web/"): fixed("GET", "/web/"),
    ("GET", "/web/static/{path:path}"): fixed("GET", "/web/static/js/app.js"),
    ("GET", "/web/hand_layouts.json"): fixed("GET", "/web/hand_layouts.json"),
    ("GET", "/web/api/robots/{robot}/model.json"): fixed("GET",
                                                         "/web/api/robots/panda/model.json"),
    ("GET", "/web/api/robots/{robot}/meshes/{mesh_id}.bin"): lambda world, column: Call(
        "GET", f"/web/api/robots/panda/meshes/{world.mesh_id}.bin"),
    ("GET", "/web/api/objects/{object_id}.json"): fixed("GET", "/web/api/objects/box_00.json"),
    ("GET", "/web/api/objects/{object_id}/mesh.bin"): fixed("GET",
                                                            "/web/api/objects/box_00/mesh.bin"),
    ("GET", "/api/v1/me"): fixed("GET", "/api/v1/me"),
    ("POST", "/api/v1/keys"): lambda world, column: Call(
        "POST", "/api/v1/keys", json={"name": f"made-by-{column}", "role": "trainer"}),
    ("GET", "/api/v1/keys"): fixed("GET", "/api/v1/keys"),
    ("DELETE", "/api/v1/keys/{key_id}"): revoke_a_victim,
    ("POST", "/api/v1/sessions"): lambda world, column: Call(
        "POST", "/api/v1/sessions", json={"task": "pick_place", "seed": 9}),
    ("GET", "/api/v1/sessions"): fixed("GET", "/api/v1/sessions"),
    ("GET", "/api/v1/sessions/{session_id}"): alice("GET"),
    ("POST", "/api/v1/sessions/{session_id}/start"): alice("POST", "/start"),
    ("POST", "/api/v1/sessions/{session_id}/pause"): alice("POST", "/pause"),
    ("POST", "/api/v1/sessions/{session_id}/reset"): lambda world, column: Call(
        "POST", f"/api/v1/sessions/{world.session['id']}/reset", json={}),
    ("POST", "/api/v1/sessions/{session_id}/rewind"): lambda world, column: Call(
        "POST", f"/api/v1/sessions/{world.session['id']}/rewind", json={"seconds": 0.5}),
    ("GET", "/api/v1/episodes"): fixed("GET", "/api/v1/episodes"),
    ("GET", "/api/v1/episodes/{episode_id}"): her_episode(),
    ("GET", "/api/v1/episodes/{episode_id}/events"): her_episode("/events"),
    ("PUT", "/api/v1/calibrations"): lambda world, column: Call(
        "PUT", "/api/v1/calibrations",
        json={**CALIBRATION, "rotation": IDENTITY, "scale": 1.0, "offsets": {}}),
    ("GET", "/api/v1/calibrations"): lambda world, column: Call(
        "GET", "/api/v1/calibrations", params=CALIBRATION),
    ("GET", "/web/dashboard"): fixed("GET", "/web/dashboard"),
    ("GET", "/api/v1/episodes/{episode_id}/review"): her_review("GET"),
    ("PUT", "/api/v1/episodes/{episode_id}/review"): her_review(
        "PUT", json={"tags": ["matrix"], "note": "checked"}),
    ("POST", "/api/v1/episodes/{episode_id}/spans"): her_review(
        "POST", "/spans", json={"start_step": 0, "end_step": 1, "label": "matrix"}),
    ("DELETE", "/api/v1/episodes/{episode_id}/spans/{span_id}"): delete_a_span,
    ("GET", "/api/v1/episodes/{episode_id}/recording"): her_episode("/recording"),
    ("GET", "/api/v1/episodes/{episode_id}/export/{format}"): her_episode("/export/maniskill"),
    **{("GET", f"/api/v1/{path}"): fixed("GET", f"/api/v1/{path}")
       for path in ("stats", "operators", "devices", "policy-versions", "datasets",
                    "training-runs", "live")},
    ("GET", "/api/v1/policies/{kind}"): fixed("GET", "/api/v1/policies/task_pick_place"),
    # No version 1 of the kind "matrix": the trainer and the admin get past the role to 404.
    ("POST", "/api/v1/policies/{kind}/promote"): lambda world, column: Call(
        "POST", "/api/v1/policies/matrix/promote", json={"version": "1"}),
    ("POST", "/api/v1/policies/{kind}/{action}"): fixed("POST", "/api/v1/policies/matrix/pin"),
    ("GET", "/api/v1/retraining/schedules"): fixed("GET", "/api/v1/retraining/schedules"),
    ("PUT", "/api/v1/retraining/schedules/{task}"): lambda world, column: Call(
        "PUT", "/api/v1/retraining/schedules/pick_place", json={"enabled": False}),
    ("POST", "/api/v1/retraining/jobs"): lambda world, column: Call(
        "POST", "/api/v1/retraining/jobs", json={"task": JOB_TASKS.get(column, "pick_place")}),
    ("GET", "/api/v1/retraining/jobs"): fixed("GET", "/api/v1/retraining/jobs"),
    ("GET", "/api/v1/retraining/jobs/{job_id}"): a_job(),
    ("POST", "/api/v1/retraining/jobs/{job_id}/cancel"): a_job("/cancel"),
    ("POST", "/api/v1/sessions/{session_id}/end"): alice("POST", "/end"),
}
WEBSOCKET = ("WS", "/api/v1/sessions/{session_id}/operator")


def send(world: World, column: str, call: Call) -> str:
    response = httpx.request(call.method, f"{world.server.base_url}{call.path}", json=call.json,
                             params=call.params, headers=world.headers(column), timeout=180,
                             trust_env=False, follow_redirects=False)
    check_shape(call, column, response)
    if call.method == "POST" and call.path == "/api/v1/sessions" and response.status_code == 201:
        world.tokens.append(response.json()["operator_token"])  # ended at once: no worker kept
        world.admin.post(f"/api/v1/sessions/{response.json()['id']}/end")
    if call.path == "/api/v1/keys" and response.status_code == 201:
        world.keys[f"made-by-{column}"] = response.json()["key"]
    return str(response.status_code)


def check_shape(call: Call, column: str, response: httpx.Response) -> None:
    """Every refusal is the one error shape; every 401 names the Bearer scheme."""
    if response.status_code in (401, 403, 404, 429):
        assert set(response.json()) == {"detail", "errors"}, (call, column, response.text)
    if response.status_code == 401:
        assert response.headers["www-authenticate"].startswith("Bearer"), (call, column)


def knock(world: World, column: str) -> str:
    """The operator socket with this caller's credential: its close code, or ``welcome``."""
    session_id = world.session["id"]
    token = world.session["operator_token"] if column == "session token" else None
    headers = {} if column == "session token" else world.headers(column)

    async def attempt() -> str:
        url = f"{world.server.ws_url}/api/v1/sessions/{session_id}/operator"
        async with websockets.connect(url, additional_headers=headers, open_timeout=30) as ws:
            await ws.send(encode(Hello(v=1, seq=0, t=time.time(), session_id=session_id,
                                       token=token)))
            try:
                while True:
                    message = await asyncio.wait_for(ws.recv(), 15)
                    if '"welcome"' in str(message):
                        return "welcome"
            except websockets.ConnectionClosed:
                return str(ws.close_code)

    return asyncio.run(attempt())


# --------------------------------------------------------------------------- the tests


def test_every_route_has_a_row_and_a_request() -> None:
    routes, table = app_routes(), documented()
    assert routes - set(table) == set(), "routes without a row in docs/security.md"
    assert set(table) - routes == set(), "rows of docs/security.md that name no route"
    assert set(REQUESTS) | {WEBSOCKET} == routes, "routes this test sends no request to"


def test_every_caller_gets_what_the_table_says(world: World) -> None:
    expected = documented()
    actual: dict[RouteKey, tuple[str, ...]] = {}
    for route in expected:  # the table's order: it is also the lifecycle's
        cells = []
        for column in COLUMNS:
            if route == WEBSOCKET:
                cells.append(knock(world, column))
            else:
                cells.append(send(world, column, REQUESTS[route](world, column)))
        actual[route] = tuple(cells)
    wrong = [f"{method} {path} [{column}]: expected {want}, got {got}"
             for (method, path), row in expected.items()
             for column, want, got in zip(COLUMNS, row, actual[(method, path)], strict=True)
             if want != got]
    total = len(expected) * len(COLUMNS)
    assert wrong == [], f"{len(wrong)} of {total} cells differ:\n" + "\n".join(wrong)


def test_an_operator_sees_only_its_own(world: World) -> None:
    session_id = world.session["id"]
    episode_id = world.episode()

    def listed(column: str, path: str, **params: str) -> set[str]:
        response = httpx.get(f"{world.server.base_url}{path}", params=params, trust_env=False,
                             headers=world.headers(column), timeout=60)
        assert response.status_code == 200, response.text
        return {item["id"] for item in response.json()["items"]}

    for column, sees in (("operator", True), ("other operator", False), ("trainer", True),
                         ("admin", True)):
        assert (session_id in listed(column, "/api/v1/sessions", limit="500")) is sees, column
        assert (episode_id in listed(column, "/api/v1/episodes", limit="1000")) is sees, column
    # Asking for someone else's by name shows nothing either.
    assert listed("other operator", "/api/v1/sessions", operator="alice") == set()
    assert listed("other operator", "/api/v1/episodes", operator="alice") == set()
    bob = httpx.get(f"{world.server.base_url}/api/v1/sessions/{session_id}", trust_env=False,
                    headers=world.headers("other operator"), timeout=60)
    unknown = httpx.get(f"{world.server.base_url}/api/v1/sessions/"
                        "00000000-0000-4000-8000-000000000000", trust_env=False,
                        headers=world.headers("other operator"), timeout=60)
    assert bob.status_code == unknown.status_code == 404  # indistinguishable from no session
    # A session an operator key creates is its operator's; naming another is refused.
    refused = httpx.post(f"{world.server.base_url}/api/v1/sessions", trust_env=False,
                         json={"task": "pick_place", "operator": "alice"}, timeout=60,
                         headers=world.headers("other operator"))
    assert refused.status_code == 403 and "own operator" in refused.json()["detail"]
    assert world.session["operator"] == "alice"


def test_the_session_records_the_key_that_created_it(world: World) -> None:
    me = world.admin.get("/api/v1/me", headers=world.headers("operator")).json()
    with Database.open(f"sqlite:///{world.server.data_dir / 'tandem.db'}") as db, \
            db.read() as tx:
        creator = session_creator(tx, world.session["id"])
    assert creator is not None and (str(creator.id), creator.name) == (me["key_id"], "alice")


def test_no_key_token_or_secret_is_in_plain_text_anywhere(world: World) -> None:
    """The log, the recordings, the database and its journal files: none holds a key (nor the
    secret half of one), a session's operator token or the server secret. (The two files that
    are meant to hold a secret, ``admin.key`` and ``secret``, are the exceptions.)"""
    data_dir = world.server.data_dir
    secret = (data_dir / SECRET_FILE).read_text().strip()
    needles = {"the server secret": secret}
    for name, key in world.keys.items():
        needles[f"key {name}"] = key
        needles[f"the secret part of key {name}"] = key.split("_", 2)[2]  # tandem_<id>_<secret>
    for index, token in enumerate(world.tokens):
        needles[f"operator token {index}"] = token
    searched = [path for path in data_dir.rglob("*")
                if path.is_file() and path.name not in ("admin.key", "secret")]
    assert any(p.suffix == ".mcap" for p in searched) and (data_dir / "server.log") in searched
    assert any(p.name.startswith("tandem.db") for p in searched)
    found = [f"{what} in {path.relative_to(data_dir)}" for path in searched
             for what, needle in needles.items() if needle.encode() in path.read_bytes()]
    assert found == []

