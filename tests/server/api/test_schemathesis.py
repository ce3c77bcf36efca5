"""Schemathesis, every check, over the REST API of a real `tandem serve`.

The schema is the app factory's (`test_the_server_publishes_it`: the very document the
session's `live_server` serves at ``/openapi.json``), and every case goes over a real socket to
that server: schemathesis' examples, coverage (boundaries, every enum value, missing and
malformed parameters, methods the path lacks, ``OPTIONS``) and fuzzing (positive and negative
data) phases, with every built-in check (`test_every_check_is_on`): ``not_a_server_error``,
``status_code_conformance``, ``content_type_conformance``, ``response_schema_conformance``,
``response_headers_conformance``, ``positive_data_acceptance``, ``negative_data_rejection``,
``missing_required_header``, ``unsupported_method``, ``allow_header_conformance``, ... (the
stateful ones, ``use_after_free`` and ``ensure_resource_availability``, need links between
operations, which this schema does not declare: they pass vacuously).

Authenticated: every case carries the admin key of the server's first start (the test
fixture key), and schemathesis' ``ignored_auth`` check sends each operation that answered 2xx
once more without it and once with a made-up one, expecting 401 (the schema declares the
``ApiKey`` bearer scheme on every ``/api/`` operation). `test_every_role_gets_answers_of_the_schema`
runs every operation again, fewer examples each, with an operator key, a trainer key and no key:
their 401s, 403s and 404s must be documented answers in the one error shape too (what each role
gets, route by route, is `tests/server/auth/test_matrix.py`'s business).

What is fuzzed: every GET route and the POST and DELETE routes that spawn nothing: ``/healthz``,
``/api/v1/sessions`` (list, detail, start/pause/reset/rewind/end), ``/api/v1/episodes``
(list, detail, events), ``/api/v1/keys`` (create, list, revoke), ``/api/v1/me``.
`test_the_api_conforms_to_its_schema` sends the generated ids, which name nothing (404,
or 422 for a malformed one); `test_real_resources_conform_to_the_schema` sends the routes with
an id one more time with the well-formed ids replaced by those of one real session of the
server and its first episode, so their 200s and 409s are checked too (``end`` comes after
``start``, ``pause`` and ``reset`` in the schema's order, so those see it live first).

Left out, on purpose:

- ``POST /api/v1/sessions``: every body it accepts spawns a simulator worker process (~5 s and a
  CPU core each), so fuzzing it would take minutes; ``test_sessions.py`` checks its 201 and its
  422s, ``test_errors.py`` its malformed bodies. (The one real session is made once.)
- ``PUT /api/v1/calibrations``: its ``rotation`` must be a proper rotation matrix
  (orthonormal, determinant +1), which no JSON Schema can state, so generated "valid" bodies are
  refused with 422; ``tests/server/web`` checks it with real rotations. Its ``GET`` is fuzzed.
- ``POST /api/v1/retraining/jobs`` and ``PUT /api/v1/retraining/schedules/{task}``: an accepted
  body queues a retraining job (or a schedule that queues them), and each job is a process that
  freezes a dataset and trains; `tests/server/retraining` checks them, their 409 and 422s.
- ``/web/...``: the operator page's assets (robot and object meshes as binary blobs, hand
  layouts), which `server.web` serves and which are not part of the REST API.

Bounded for CI: ``max_examples`` per operation and phase, derandomized (the same cases every
run): about 25 s in all, the server's start and the one session included.
"""

from __future__ import annotations

import re
import time
from collections.abc import Iterator
from datetime import datetime
from typing import Any

import httpx
import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import CHECKS, load_all_checks

from server.api.params import UUID_PATTERN
from server.app import create_app
from tests.server.live_server import LiveServer, api_client, create_session, end_session

MAX_EXAMPLES = 100
REAL_MAX_EXAMPLES = 15  # each reset ends an episode and starts the next in the worker

# Built at collection so that pytest can list one test per operation.
OPENAPI: dict[str, Any] = create_app().openapi()
schema = (schemathesis.openapi.from_dict(OPENAPI)
          .exclude(method="POST", path="/api/v1/sessions")
          .exclude(method="PUT", path="/api/v1/calibrations")
          .exclude(method="POST", path="/api/v1/retraining/jobs")
          .exclude(method="PUT", path="/api/v1/retraining/schedules/{task}")
          .exclude(path_regex="^/web/"))
# The key is real and sent with every case (the admin's); schemathesis does not make up
# Authorization headers of its own, and its ``ignored_auth`` check still sends each operation
# once without the key and once with a wrong one, expecting 401.
schema.config.generation.update(with_security_parameters=False)
with_ids = schema.include(path_regex=r"\{(session|episode)_id\}")
UUID = re.compile(UUID_PATTERN)
FUZZ = settings(max_examples=MAX_EXAMPLES, derandomize=True, database=None, deadline=None,
                suppress_health_check=list(HealthCheck))


def test_the_server_publishes_it(live_server: LiveServer) -> None:
    assert httpx.get(f"{live_server.base_url}/openapi.json").json() == OPENAPI


def test_every_check_is_on() -> None:
    """`call_and_validate()` with no ``checks`` runs every registered check the config enables:
    all of them, none switched off."""
    load_all_checks()
    config = schema.config.checks_config_for()
    names = CHECKS.get_all_names()
    assert {"not_a_server_error", "status_code_conformance", "content_type_conformance",
            "response_schema_conformance", "response_headers_conformance",
            "negative_data_rejection", "positive_data_acceptance", "unsupported_method",
            "allow_header_conformance", "missing_required_header"} <= set(names)
    assert [n for n in names if not config.get_by_name(name=n).enabled] == []


def _time(value: object) -> datetime | None:
    try:
        return datetime.fromisoformat(str(value).replace("Z", "+00:00").replace("z", "+00:00"))
    except ValueError:
        return None


def _positive(case: schemathesis.Case) -> bool:
    """A case generated to be valid (negative ones may keep what they hold: it is refused)."""
    return case.meta is not None and case.meta.generation.mode.is_positive


def keep_the_time_window(case: schemathesis.Case) -> None:
    """``started_before`` must be after ``started_after``: a rule between two parameters,
    which OpenAPI cannot state (their descriptions say it; the route answers 422 otherwise), so
    the test keeps it for the generated cases: an empty or inverted window loses
    ``started_before``. (A `map_query` hook would do it, but the coverage phase applies none.)
    The same for the selection's bounds (``min_interventions`` <= ``max_interventions``, the
    human share's), on the list and on the statistics, which share the selection."""
    query = case.query
    if case.operation.path not in ("/api/v1/episodes", "/api/v1/stats", "/api/v1/sessions") \
            or not query or not _positive(case):
        return
    for window in ("started", "created"):  # the episodes' start, the sessions' creation
        after, before = _time(query.get(f"{window}_after")), _time(query.get(f"{window}_before"))
        if after is not None and before is not None and after.tzinfo and before.tzinfo \
                and after >= before:
            del query[f"{window}_before"]
    # A cursor is a token only the server makes (the position after a row it listed): no
    # schema can generate a valid one, and a made-up one is a 422; a positive case has none.
    query.pop("cursor", None)
    for bound in ("interventions", "human_share"):
        low, high = query.get(f"min_{bound}"), query.get(f"max_{bound}")
        try:
            inverted = low is not None and high is not None and float(low) > float(high)
        except (TypeError, ValueError):
            inverted = False
        if inverted:
            del query[f"max_{bound}"]


def keep_a_span_inside(case: schemathesis.Case) -> None:
    """A marked span must end after it starts and within the episode's steps: rules between
    fields and against the episode, which a schema cannot state (the route answers 422), so a
    generated valid span becomes steps [0, 1), which every recorded episode has."""
    if case.operation.path.endswith("/spans") and case.method.upper() == "POST" \
            and _positive(case) and isinstance(case.body, dict):
        case.body.update(start_step=0, end_step=1)


@schema.parametrize()
@FUZZ
def test_the_api_conforms_to_its_schema(case: schemathesis.Case, live_server: LiveServer
                                        ) -> None:
    keep_the_time_window(case)
    keep_a_span_inside(case)
    case.call_and_validate(base_url=live_server.base_url, headers=live_server.auth_headers)


ROLE_MAX_EXAMPLES = 10
ROLES = ("operator", "trainer", None)  # None: no key at all


@pytest.fixture(scope="module")
def role_headers(live_server: LiveServer) -> dict[str | None, dict[str, str]]:
    """The Authorization header of a fresh key per role (none for None)."""
    headers: dict[str | None, dict[str, str]] = {None: {}}
    with api_client(live_server) as client:
        for role in ROLES:
            if role is not None:
                created = client.post("/api/v1/keys", json={"name": f"fuzz-{role}",
                                                             "role": role})
                assert created.status_code == 201, created.text
                headers[role] = {"Authorization": f"Bearer {created.json()['key']}"}
    return headers


@pytest.mark.parametrize("role", ROLES, ids=lambda r: r or "no-key")
@schema.parametrize()
@settings(FUZZ, max_examples=ROLE_MAX_EXAMPLES)
def test_every_role_gets_answers_of_the_schema(case: schemathesis.Case, live_server: LiveServer,
                                               role_headers: dict[str | None, dict[str, str]],
                                               role: str | None) -> None:
    """The same checks with the other roles' keys and with none: their 403s, 404s (another
    operator's resources) and 401s are documented answers in the one error shape too."""
    keep_the_time_window(case)
    keep_a_span_inside(case)
    case.call_and_validate(base_url=live_server.base_url, headers=role_headers[role])


@pytest.fixture(scope="module")
def real_ids(live_server: LiveServer) -> Iterator[dict[str, str]]:
    """One running session of the live server and the id of its first episode."""
    session = create_session(live_server, operator="schemathesis", seed=11)
    try:
        with api_client(live_server, timeout=30) as client:
            deadline = time.monotonic() + 30
            while True:  # the journal indexes the episode off the event loop
                page = client.get("/api/v1/episodes", params={"session_id": session["id"]}).json()
                if page["items"] or time.monotonic() > deadline:
                    break
                time.sleep(0.1)
        assert page["items"], f"session {session['id']}: no episode indexed in 30 s"
        yield {"session_id": session["id"], "episode_id": page["items"][0]["id"]}
    finally:
        end_session(live_server, session["id"])


@with_ids.parametrize()
@settings(FUZZ, max_examples=REAL_MAX_EXAMPLES)
def test_real_resources_conform_to_the_schema(case: schemathesis.Case, live_server: LiveServer,
                                              real_ids: dict[str, str]) -> None:
    """Well-formed ids become the real ones (malformed ones stay: those cases test the 422).
    A valid reset's ``object`` is left out: which objects are valid depends on the session's
    task and split, a rule across resources that the schema cannot state (the 422 lists
    them)."""
    for name, real in real_ids.items():
        if UUID.fullmatch(str(case.path_parameters.get(name))):
            case.path_parameters[name] = real
    if _positive(case) and isinstance(case.body, dict) and "object" in case.body:
        del case.body["object"]
    keep_a_span_inside(case)
    # Which moments a rewind can reach depends on how far the session's episode has got (a
    # reset of the paused session leaves it none): a rule across resources, its 422 naming the
    # range, so a valid rewind may be refused; its answers are still checked against the schema.
    rewind = case.operation.path.endswith("/rewind") and _positive(case)
    case.call_and_validate(base_url=live_server.base_url, headers=live_server.auth_headers,
                           excluded_checks=[_check("positive_data_acceptance")] if rewind
                           else None)


def _check(name: str) -> Any:
    load_all_checks()
    return next(check for check in CHECKS.get_all() if check.__name__ == name)
