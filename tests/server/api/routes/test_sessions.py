"""REST lifecycle and bad parameters, against a real `tandem serve`."""

from __future__ import annotations

import asyncio
import itertools
import time
from collections.abc import Iterator

import httpx
import pytest

from protocol import CloseCode
from tests.server.live_server import LiveServer, api_client
from tests.server.operator_socket import OperatorSocket


@pytest.fixture()
def api(live_server: LiveServer) -> Iterator[httpx.Client]:
    with api_client(live_server, timeout=180) as client:
        yield client


def test_healthz_and_openapi(api: httpx.Client) -> None:
    assert api.get("/healthz").json()["status"] == "ok"
    spec = api.get("/openapi.json").json()
    paths = spec["paths"]
    for path in ("/api/v1/sessions", "/api/v1/sessions/{session_id}",
                 "/api/v1/sessions/{session_id}/start", "/api/v1/sessions/{session_id}/pause",
                 "/api/v1/sessions/{session_id}/reset", "/api/v1/sessions/{session_id}/end",
                 "/api/v1/episodes", "/api/v1/episodes/{episode_id}",
                 "/api/v1/episodes/{episode_id}/events"):
        assert path in paths, path


@pytest.mark.parametrize(
    ("body", "needle"),
    [({"task": "juggle"}, "valid tasks: pick_place, stack, insertion"),
     ({"task": "stack", "robot": "ur5"}, "valid robots: xarm7_ability, panda"),
     ({"task": "stack", "mode": "autopilot"}, "valid modes: teleop"),
     ({"task": "stack", "robot": "panda", "mode": "assist-neural"}, "needs a grasp policy"),
     ({"task": "pick_place", "robot": "panda", "mode": "copilot"},
      "mode 'copilot' needs a dexterous hand with fingertip contact sensing"),
     ({"task": "pick_place", "robot": "panda", "mode": "autonomy"},
      "mode 'autonomy' runs a task policy, which is trained for robot xarm7_ability"),
     ({"task": "stack", "mode": "copilot", "hand_policy": "gripper"},
      "valid hand policies: learned, force-controller"),
     ({"task": "stack", "hand_policy": "learned"}, "hand_policy is for mode copilot"),
     ({"task": "stack", "seed": -1}, "greater than or equal to 0"),
     ({"task": "stack", "colour": "red"}, "Extra inputs are not permitted"),
     ({"task": "stack", "object_split": "test"}, "valid object_splits: train, held_out"),
     ({"task": "stack", "camera_jitter": 0.5}, "less than or equal to 0.3"),
     ({"task": "stack", "camera_jitter": -0.1}, "greater than or equal to 0"),
     ({"task": "pick_place", "mode": "autonomy", "autonomy": {"no_progress": 1.0}},
      "unknown autonomy setting 'no_progress'"),
     ({"task": "pick_place", "mode": "autonomy", "autonomy": {"detectors": 0}},
      "autonomy setting 'detectors' cannot be 0"),
     ({"task": "pick_place", "mode": "autonomy", "autonomy": {"uncertain_steps": 0}},
      "autonomy setting 'uncertain_steps' cannot be 0"),
     ({"task": "pick_place", "autonomy": {"detectors": False}},
      "autonomy settings are for mode autonomy, not 'teleop'"),
     ({}, "Field required")],
)
def test_create_rejects_bad_parameters_with_clear_422s(api: httpx.Client, body: dict,
                                                       needle: str) -> None:
    response = api.post("/api/v1/sessions", json=body)
    assert response.status_code == 422
    assert needle in response.text


def test_bad_list_filters_are_422_and_unknown_ids_404(api: httpx.Client) -> None:
    assert api.get("/api/v1/sessions", params={"task": "juggle"}).status_code == 422
    assert api.get("/api/v1/sessions", params={"status": "sleeping"}).status_code == 422
    assert api.get("/api/v1/sessions", params={"limit": 0}).status_code == 422
    unknown = "00000000-0000-4000-8000-000000000000"
    for method, path in (("GET", ""), ("POST", "/start"), ("POST", "/pause"),
                         ("POST", "/reset"), ("POST", "/end")):
        response = api.request(method, f"/api/v1/sessions/nope{path}")  # not an id at all
        assert response.status_code == 422
        assert response.json()["errors"][0]["loc"] == ["path", "session_id"]
        assert "must be a UUID" in response.json()["detail"]
        response = api.request(method, f"/api/v1/sessions/{unknown}{path}")
        assert response.status_code == 404
        assert response.json() == {"detail": f"no session '{unknown}'", "errors": []}
    for path in ("", "/events"):
        response = api.get(f"/api/v1/episodes/nope{path}")
        assert response.status_code == 422 and "must be a UUID" in response.json()["detail"]
        assert response.json()["errors"][0]["loc"] == ["path", "episode_id"]
        response = api.get(f"/api/v1/episodes/{unknown}{path}")
        assert response.status_code == 404 and unknown in response.json()["detail"]
    assert api.get(f"/api/v1/episodes/{unknown}/events", params={"limit": 0}).status_code == 422


def test_session_lifecycle(api: httpx.Client, live_server: LiveServer) -> None:
    created = api.post("/api/v1/sessions",
                       json={"task": "stack", "robot": "panda", "operator": "ada", "seed": 7})
    assert created.status_code == 201
    body = created.json()
    session_id = body["id"]
    assert body["status"] in ("starting", "ready") and body["operator_token"]
    assert body["operator_url"] == f"/api/v1/sessions/{session_id}/operator"
    assert "operator_token" not in api.get(f"/api/v1/sessions/{session_id}").json()

    assert api.post(f"/api/v1/sessions/{session_id}/pause").status_code == 409  # not running

    started = api.post(f"/api/v1/sessions/{session_id}/start").json()
    assert started["status"] == "running" and started["episode"] == 0
    assert started["episodes"][0]["seed"] == 7 and started["worker"]["alive"]
    assert api.post(f"/api/v1/sessions/{session_id}/start").json()["status"] == "running"

    assert api.post(f"/api/v1/sessions/{session_id}/pause").json()["status"] == "paused"
    reset = api.post(f"/api/v1/sessions/{session_id}/reset", json={"seed": 42}).json()
    assert reset["status"] == "paused" and reset["episode"] == 1
    assert [e["status"] for e in reset["episodes"]] == ["aborted", "running"]
    assert reset["episodes"][0]["reason"] == "reset" and reset["episodes"][1]["seed"] == 42
    assert api.post(f"/api/v1/sessions/{session_id}/start").json()["status"] == "running"
    detail = api.post(f"/api/v1/sessions/{session_id}/reset").json()
    assert detail["episodes"][-1]["seed"] == 7 + 2  # default: session seed + index

    listed = api.get("/api/v1/sessions", params={"status": "running", "robot": "panda",
                                                 "operator": "ada"}).json()
    assert [s["id"] for s in listed["items"]] == [session_id] and listed["total"] == 1
    assert api.get("/api/v1/sessions", params={"task": "insertion", "robot": "panda"}
                   ).json()["total"] == 0
    everything = api.get("/api/v1/sessions", params={"limit": 1}).json()
    assert len(everything["items"]) == 1 and everything["limit"] == 1
    assert api.get("/api/v1/sessions", params={"offset": everything["total"]}
                   ).json()["items"] == []

    ended = api.post(f"/api/v1/sessions/{session_id}/end").json()
    assert ended["status"] == "ended" and ended["ended_at"] is not None
    assert ended["episodes"][-1]["status"] == "aborted"
    assert ended["episodes"][-1]["reason"] == "session_end"
    assert ended["worker"]["alive"] is False
    assert api.post(f"/api/v1/sessions/{session_id}/end").json()["status"] == "ended"
    for action in ("start", "pause", "reset"):
        response = api.post(f"/api/v1/sessions/{session_id}/{action}")
        assert response.status_code == 409 and "ended" in response.json()["detail"]

    async def join_ended() -> int | None:
        # The server closes at once: an ended session admits nobody, hello or not.
        operator = await OperatorSocket.open(live_server.ws_url, session_id)
        code, _ = await operator.closed()
        return code

    assert asyncio.run(join_ended()) == CloseCode.SESSION_NOT_FOUND

    # The episodes are in the recordings directory, one MCAP file each ...
    recordings = sorted((live_server.data_dir / "recordings" / session_id).glob("*.mcap"))
    assert len(recordings) == len(ended["episodes"])
    # ... and in the database index, with the same outcomes (written off the event loop, so
    # give the journal a moment).
    expected = [(e["index"], e["status"], e["steps"]) for e in ended["episodes"]]
    for _ in range(50):
        page = api.get("/api/v1/episodes", params={"session_id": session_id,
                                                   "sort": "started_at"}).json()
        indexed = [(e["index"], e["status"], e["steps"]) for e in page["items"]]
        if indexed == expected:
            break
        time.sleep(0.1)
    assert indexed == expected and page["total"] == 3
    first = page["items"][0]
    assert (first["task"], first["robot"], first["seed"]) == ("stack", "panda", 7)
    assert first["recording_key"] == f"recordings/{session_id}/{recordings[0].name}"
    held = api.get("/api/v1/episodes", params={"session_id": session_id,
                                               "control_source": "hold"}).json()
    assert held["total"] == 3  # every episode starts in hold (no operator input yet)
    assert api.get("/api/v1/episodes", params={"status": "sleeping"}).status_code == 422

    # One episode in detail: its control segments tile its steps, in order ...
    detail = api.get(f"/api/v1/episodes/{first['id']}").json()
    assert (detail["id"], detail["steps"], detail["seed"]) == (first["id"], first["steps"], 7)
    segments = detail["control_segments"]
    # The first recorded step is a hold (no operator yet); the zero-step hold the episode was
    # opened in (failure:no_input) is not kept as an empty segment.
    assert segments[0]["source"] == "hold" and segments[0]["trigger"].startswith("failure:")
    assert all(s["end_step"] > s["start_step"] and s["start_sim_time"] is not None
               for s in segments)
    assert [s["ordinal"] for s in segments] == list(range(len(segments)))
    assert segments[0]["start_step"] == 0 and segments[-1]["end_step"] == first["steps"]
    assert all(a["end_step"] == b["start_step"] for a, b in itertools.pairwise(segments))
    assert sum(detail["steps_by_source"].values()) == first["steps"]
    # ... and its events (control changes, the episode's start and end) come oldest first.
    events = api.get(f"/api/v1/episodes/{first['id']}/events").json()
    assert events["total"] == len(events["items"]) > 0
    stamps = [e["occurred_at"] for e in events["items"]]
    assert stamps == sorted(stamps)
    kind = events["items"][0]["kind"]
    only = api.get(f"/api/v1/episodes/{first['id']}/events", params={"kind": kind}).json()
    assert only["total"] >= 1 and {e["kind"] for e in only["items"]} == {kind}
    paged = api.get(f"/api/v1/episodes/{first['id']}/events",
                    params={"limit": 1, "offset": events["total"] - 1}).json()
    assert paged["items"] == events["items"][-1:]
