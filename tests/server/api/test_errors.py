"""The REST error contract: one error shape (`server.api.errors.ErrorBody`) for every error,
every status documented, the vocabularies and bounds stated in the schema, ``Allow`` right.

The schema half reads the app factory's OpenAPI; the behaviour half asks a real `tandem serve`.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from server.api.errors import ErrorBody
from server.api.params import MAX_OFFSET, UUID_PATTERN
from server.api.schemas import SessionStatus
from server.app import create_app
from server.arbiter import AVAILABLE_MODES
from server.catalog import ROBOTS, TASKS
from storage.db.vocabulary import ControlSource, EpisodeStatus
from tests.server.live_server import LiveServer, api_client

OPENAPI: dict[str, Any] = create_app().openapi()
COMPONENTS = OPENAPI["components"]["schemas"]
API_OPERATIONS = [(path, method, operation) for path, item in OPENAPI["paths"].items()
                  for method, operation in item.items()
                  if path.startswith("/api/v1/") or path == "/healthz"]
UNKNOWN = "00000000-0000-4000-8000-000000000000"


def _ref(response: dict[str, Any]) -> str | None:
    return response.get("content", {}).get("application/json", {}).get("schema", {}).get("$ref")


def _parameter(path: str, method: str, name: str) -> dict[str, Any]:
    (found,) = [p for p in OPENAPI["paths"][path][method]["parameters"] if p["name"] == name]
    return found["schema"]


def _string_enum(schema: dict[str, Any]) -> list[str]:
    """The enum of a (maybe optional, maybe $ref'd) string parameter or property."""
    for branch in schema.get("anyOf", [schema]):
        if "$ref" in branch:
            branch = COMPONENTS[branch["$ref"].rsplit("/", 1)[1]]
        if "enum" in branch:
            return [v for v in branch["enum"] if v is not None]
    return [v for v in schema.get("enum", []) if v is not None]


def test_every_error_status_has_the_one_error_shape() -> None:
    assert "HTTPValidationError" not in COMPONENTS and "ValidationError" not in COMPONENTS
    assert COMPONENTS["ErrorBody"]["required"] == ["detail", "errors"]
    for path, method, operation in API_OPERATIONS:
        responses = operation["responses"]
        errors = {code: r for code, r in responses.items() if not code.startswith("2")}
        assert all(_ref(r) == "#/components/schemas/ErrorBody" for r in errors.values()), path
        if operation.get("parameters") or "requestBody" in operation:
            assert "422" in errors, (method, path)
        if "{session_id}" in path or "{episode_id}" in path:
            assert "404" in errors, (method, path)
        if path.startswith("/api/v1/sessions/{session_id}/"):
            assert "409" in errors, (method, path)


def test_the_vocabularies_are_enums_from_their_one_definition() -> None:
    create = COMPONENTS["SessionCreate"]["properties"]
    assert _string_enum(create["task"]) == list(TASKS)
    assert _string_enum(create["robot"]) == list(ROBOTS)
    assert _string_enum(create["mode"]) == list(AVAILABLE_MODES)
    for path in ("/api/v1/sessions", "/api/v1/episodes"):
        assert _string_enum(_parameter(path, "get", "task")) == list(TASKS)
        assert _string_enum(_parameter(path, "get", "robot")) == list(ROBOTS)
        assert _string_enum(_parameter(path, "get", "mode")) == list(AVAILABLE_MODES)
    assert _string_enum(_parameter("/api/v1/sessions", "get", "status")) == list(SessionStatus)
    assert _string_enum(COMPONENTS["SessionOut"]["properties"]["status"]) == list(SessionStatus)
    assert COMPONENTS["EpisodeStatus"]["enum"] == list(EpisodeStatus)
    assert COMPONENTS["ControlSource"]["enum"] == list(ControlSource)
    assert _string_enum(_parameter("/api/v1/episodes", "get", "control_source")) == list(
        ControlSource)
    for model in ("IndexedEpisode", "EpisodeOut"):
        assert COMPONENTS[model]["properties"]["status"] == {
            "$ref": "#/components/schemas/EpisodeStatus"}
    segment = COMPONENTS["ControlSegmentOut"]["properties"]["source"]
    assert segment == {"$ref": "#/components/schemas/ControlSource"}


def test_ids_and_pages_have_their_rules_in_the_schema() -> None:
    for path, _method, operation in API_OPERATIONS:
        for parameter in operation.get("parameters", []):
            schema = parameter["schema"]
            if parameter["name"] in ("session_id", "episode_id"):
                assert (schema["format"], schema["pattern"]) == ("uuid", UUID_PATTERN), path
            if parameter["name"] == "offset":
                assert (schema["minimum"], schema["maximum"]) == (0, MAX_OFFSET), path
            if parameter["name"] == "limit":
                assert schema["minimum"] == 1 and schema["maximum"] in (500, 1000), path
    operator = _parameter("/api/v1/episodes", "get", "operator")
    assert "pattern" in operator and operator["anyOf"][0]["minLength"] == 1


@pytest.fixture()
def api(live_server: LiveServer) -> Iterator[httpx.Client]:
    with api_client(live_server, timeout=60) as client:
        yield client


def _error(response: httpx.Response, status: int) -> ErrorBody:
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/json"
    body = ErrorBody.model_validate(response.json())
    assert body.detail
    assert bool(body.errors) == (status == 422), body  # only a 422 lists invalid inputs
    return body


@pytest.mark.parametrize("path", ["/api/v1/sessions", "/api/v1/episodes",
                                  f"/api/v1/episodes/{UNKNOWN}/events"])
@pytest.mark.parametrize("name", ["offset", "limit"])
def test_huge_pages_are_422_not_500(api: httpx.Client, path: str, name: str) -> None:
    # Was 500: "Python int too large to convert to SQLite INTEGER".
    body = _error(api.get(path, params={name: "99999999999999999999"}), 422)
    assert [e.loc for e in body.errors] == [["query", name]]
    _error(api.get(path, params={name: str(MAX_OFFSET + 1)}), 422)
    if name == "offset":
        assert api.get(path, params={name: str(MAX_OFFSET)}).status_code in (200, 404)


def test_every_way_to_fail_answers_the_one_shape(api: httpx.Client) -> None:
    _error(api.get("/api/v1/nothing-here"), 404)  # no route
    _error(api.get(f"/api/v1/sessions/{UNKNOWN}"), 404)  # a domain error (SessionNotFound)
    _error(api.get(f"/api/v1/episodes/{UNKNOWN}"), 404)
    _error(api.delete("/api/v1/sessions"), 405)
    body = _error(api.get("/api/v1/sessions", params={"limit": 0, "task": "juggle"}), 422)
    assert {tuple(e.loc) for e in body.errors} == {("query", "limit"), ("query", "task")}
    assert "query.limit" in body.detail and "query.task" in body.detail
    body = _error(api.get("/api/v1/episodes", params={"started_after": "2026-01-02T00:00:00Z",
                                                      "started_before": "2026-01-01T00:00:00Z"}),
                  422)  # the route's own check
    assert body.errors[0].loc == ["query", "started_before"]
    body = _error(api.post("/api/v1/sessions", content=b"{", headers={
        "content-type": "application/json"}), 422)
    assert body.errors[0].type == "json_invalid"
    _error(api.post("/api/v1/sessions", content=b"\xff", headers={
        "content-type": "application/json"}), 400)
    body = _error(api.post("/api/v1/sessions", json={"task": "stack", "seed": True}), 422)
    assert body.errors[0].loc == ["body", "seed"]  # strict: true is not a seed


@pytest.mark.parametrize(("path", "allow"), [
    ("/api/v1/sessions", "GET, OPTIONS, POST"),
    (f"/api/v1/sessions/{UNKNOWN}", "GET, OPTIONS"),
    (f"/api/v1/sessions/{UNKNOWN}/start", "OPTIONS, POST"),
    ("/api/v1/episodes", "GET, OPTIONS"),
    ("/api/v1/calibrations", "GET, OPTIONS, PUT"),
    ("/healthz", "GET, OPTIONS"),
])
def test_allow_names_every_method_of_the_path(api: httpx.Client, path: str, allow: str) -> None:
    options = api.options(path)
    assert (options.status_code, options.headers["allow"], options.content) == (204, allow, b"")
    wrong = api.request("PATCH", path)
    assert wrong.headers["allow"] == allow
    _error(wrong, 405)


def test_options_on_no_path_is_404(api: httpx.Client) -> None:
    response = api.options("/api/v1/nothing-here")
    _error(response, 404)
    assert "allow" not in response.headers
