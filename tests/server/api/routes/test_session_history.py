"""Sessions of earlier server runs over REST, and resets that choose the object.

A real `tandem serve` on a data directory whose SQLite index already holds six sessions of
"earlier runs" (written with the storage repositories, as the journal writes them), one of them
left running by a "crash"; and one real session this server runs, browsed again after a
restart on the same database.
"""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import httpx
import pytest

from server.launcher import ServerProcess
from storage.db import (
    Database,
    append_control_segment,
    create_episode,
    create_session,
    ensure_operator,
    finish_episode,
    list_events,
)
from storage.db.migrate import upgrade_database
from storage.db.sessions import set_session_status
from storage.recording import read_meta
from tests.server.conftest import TEST_SERVER_ENV
from tests.server.live_server import api_client

T0 = datetime(2026, 1, 5, 9, 0, tzinfo=UTC)
# (task, robot, operator, final session status, episode outcomes); created a minute apart.
EARLIER_RUNS: list[tuple[str, str, str, str, list[str]]] = [
    ("pick_place", "xarm7_ability", "hist-ada", "ended", ["succeeded", "failed"]),
    ("stack", "panda", "hist-ada", "failed", ["aborted"]),
    ("insertion", "panda", "hist-bob", "ended", []),
    ("pick_place", "panda", "hist-ada", "ended", ["aborted"]),
    ("stack", "xarm7_ability", "hist-bob", "running", ["running"]),  # the server crashed
    ("pick_place", "xarm7_ability", "hist-ada", "ended", ["succeeded"]),
]


def _database_url(data_dir: Path) -> str:
    return f"sqlite:///{data_dir / 'tandem.db'}"


def _index_earlier_runs(data_dir: Path) -> list[str]:
    """The sessions of EARLIER_RUNS in the index; their ids, in creation order."""
    data_dir.mkdir(parents=True, exist_ok=True)
    upgrade_database(_database_url(data_dir))
    database = Database.open(_database_url(data_dir))
    ids = []
    with database.transaction() as tx:
        for i, (task, robot, operator, final, outcomes) in enumerate(EARLIER_RUNS):
            at = T0 + timedelta(minutes=i)
            row = create_session(tx, task=task, robot=robot, mode="teleop", seed=100 + i,
                                 operator_id=ensure_operator(tx, operator).id, created_at=at)
            set_session_status(tx, row.id, "running", at=at)
            for j, outcome in enumerate(outcomes):
                episode = create_episode(tx, row.id, seed=100 + i + j, control_hz=20.0,
                                         started_at=at + timedelta(seconds=10 * j))
                append_control_segment(tx, episode.id, source="human", trigger="manual",
                                       start_step=0, started_at=at)
                if outcome != "running":
                    finish_episode(tx, episode.id, status=outcome, step_count=40 + j,
                                   sim_duration_s=2.0 + j,
                                   ended_at=at + timedelta(seconds=10 * j + 9),
                                   failure_reason=None if outcome == "succeeded" else "timeout")
            if final != "running":
                set_session_status(tx, row.id, final, at=at + timedelta(seconds=30),
                                   reason="worker exited with code -9" if final == "failed"
                                   else None)
            ids.append(str(row.id))
    database.close()
    return ids


@pytest.fixture(scope="module")
def earlier(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ServerProcess, list[str]]]:
    data_dir = tmp_path_factory.mktemp("tandem-history")
    ids = _index_earlier_runs(data_dir)
    server = ServerProcess(data_dir, TEST_SERVER_ENV)
    with server.running():
        yield server, ids


@pytest.fixture()
def api(earlier: tuple[ServerProcess, list[str]]) -> Iterator[httpx.Client]:
    with api_client(earlier[0], timeout=180) as client:
        yield client


def _ids(page: dict[str, Any]) -> list[str]:
    return [s["id"] for s in page["items"]]


def test_earlier_runs_are_listed_newest_first_with_what_the_index_knows(
        api: httpx.Client, earlier: tuple[ServerProcess, list[str]]) -> None:
    ids = earlier[1]
    page = api.get("/api/v1/sessions", params={"operator": "hist-bob"}).json()
    assert _ids(page) == [ids[4], ids[2]] and page["total"] == 2
    crashed, plain = page["items"]
    # Start-up marked what the crashed run left running "interrupted": it shows just that.
    assert (crashed["status"], crashed["failure"]) == ("interrupted", "server_restart")
    assert crashed["ended_at"] is not None and crashed["operator_connected"] is False
    assert (crashed["episodes_count"], crashed["episode"]) == (1, 0)
    assert (plain["status"], plain["episodes_count"], plain["episode"]) == ("ended", 0, None)
    assert (plain["task"], plain["robot"], plain["mode"], plain["seed"]) == (
        "insertion", "panda", "teleop", 102)
    assert plain["control_hz"] > 0


def test_filters_and_pages_run_over_the_index(api: httpx.Client,
                                              earlier: tuple[ServerProcess, list[str]]) -> None:
    ids = earlier[1]
    ada = [ids[5], ids[3], ids[1], ids[0]]

    def get(**params: Any) -> dict[str, Any]:
        response = api.get("/api/v1/sessions", params=params)
        assert response.status_code == 200, response.text
        return response.json()

    assert _ids(get(operator="hist-ada")) == ada
    pages = [get(operator="hist-ada", limit=3, offset=offset) for offset in (0, 3, 6)]
    assert [_ids(p) for p in pages] == [ada[:3], ada[3:], []]
    assert {p["total"] for p in pages} == {4}
    assert _ids(get(operator="hist-ada", status="ended")) == [ids[5], ids[3], ids[0]]
    assert _ids(get(operator="hist-ada", status="failed")) == [ids[1]]
    assert get(operator="hist-ada", status="failed")["items"][0]["failure"] == (
        "worker exited with code -9")
    assert _ids(get(status="interrupted", task="stack", robot="xarm7_ability")) == [ids[4]]
    assert _ids(get(operator="hist-ada", task="pick_place", robot="panda")) == [ids[3]]
    assert get(operator="hist-ada", mode="assist-neural")["total"] == 0
    assert get(operator="hist-ada", status="ready")["total"] == 0  # never in the index
    assert get(operator="nobody")["total"] == 0


@pytest.mark.parametrize("params", [{"status": "sleeping"}, {"task": "juggle"},
                                    {"robot": "ur5"}, {"mode": "autopilot"}, {"limit": 0},
                                    {"limit": 501}, {"offset": -1}, {"limit": "ten"},
                                    {"operator": "x" * 129}])
def test_bad_list_parameters_are_422(api: httpx.Client, params: dict[str, Any]) -> None:
    response = api.get("/api/v1/sessions", params=params)
    assert response.status_code == 422, response.text
    assert next(iter(params)) in response.text  # the 422 names the parameter


def test_the_detail_of_an_earlier_session_comes_from_the_index(
        api: httpx.Client, earlier: tuple[ServerProcess, list[str]]) -> None:
    ids = earlier[1]
    detail = api.get(f"/api/v1/sessions/{ids[0]}").json()
    assert detail["worker"] is None and detail["status"] == "ended"
    assert detail["operator"] == "hist-ada" and detail["episode"] == 1
    episodes = [(e["index"], e["seed"], e["status"], e["reason"], e["steps"], e["sim_time"])
                for e in detail["episodes"]]
    assert episodes == [(0, 100, "succeeded", None, 40, 2.0),
                        (1, 101, "failed", "timeout", 41, 3.0)]
    crashed = api.get(f"/api/v1/sessions/{ids[4]}").json()
    assert [(e["status"], e["reason"]) for e in crashed["episodes"]] == [
        ("interrupted", "server_restart")]
    unknown = "0190f1a2-0000-7000-8000-000000000000"
    response = api.get(f"/api/v1/sessions/{unknown}")
    assert response.status_code == 404 and f"no session '{unknown}'" in response.text
    assert api.get("/api/v1/sessions/not-an-id").status_code == 422  # not a UUID


def test_the_events_filter_takes_the_old_name_of_control(
        api: httpx.Client, earlier: tuple[ServerProcess, list[str]]) -> None:
    first = api.get("/api/v1/episodes", params={"session_id": earlier[1][0],
                                                "sort": "started_at"}).json()["items"][0]
    path = f"/api/v1/episodes/{first['id']}/events"
    control = api.get(path, params={"kind": "control"}).json()
    assert control["total"] == 1 and control["items"][0]["kind"] == "control"
    assert control["items"][0]["payload"]["source"] == "human"
    # `control_change`, the index's name for it before migration 0004, finds the same events.
    assert api.get(path, params={"kind": "control_change"}).json() == control
    assert api.get(path, params={"kind": "episode_start"}).json()["total"] == 0


@pytest.mark.parametrize("action", ["start", "pause", "reset", "end"])
def test_an_earlier_session_cannot_be_driven(api: httpx.Client,
                                             earlier: tuple[ServerProcess, list[str]],
                                             action: str) -> None:
    session_id = earlier[1][0]
    response = api.post(f"/api/v1/sessions/{session_id}/{action}")
    assert response.status_code == 409
    assert response.json()["detail"] == (f"session {session_id} is not live in this server: "
                                         "it is ended, from an earlier server run")


def test_reset_chooses_the_object_and_the_session_survives_a_restart(
        api: httpx.Client, earlier: tuple[ServerProcess, list[str]]) -> None:
    server, ids = earlier
    created = api.post("/api/v1/sessions", json={"task": "stack", "robot": "panda",
                                                 "operator": "hist-live", "seed": 3})
    assert created.status_code == 201, created.text
    session_id = created.json()["id"]
    reset_path = f"/api/v1/sessions/{session_id}/reset"
    assert api.post(f"/api/v1/sessions/{session_id}/start").json()["status"] == "running"

    # This run's session is listed first, live, ahead of the indexed ones.
    newest = api.get("/api/v1/sessions", params={"limit": 1}).json()
    assert _ids(newest) == [session_id] and newest["total"] == len(ids) + 1
    assert newest["items"][0]["status"] == "running"
    for offset, expected in ((1, ids[5]), (2, ids[4]), (len(ids), ids[0])):
        page = api.get("/api/v1/sessions", params={"limit": 1, "offset": offset}).json()
        assert _ids(page) == [expected], offset

    for body, needle in (
        ({"object": "teapot"},
         "valid objects: hex_prism_00, hex_prism_01, hex_prism_02, hex_prism_03"),
        ({"object": "cylinder_00"}, "not in the object set of stack"),
        ({"object": "hex_prism_01", "object_split": "held_out"},
         "valid objects: hex_prism_00"),
        ({"object_split": "test"}, "valid object_splits: train, held_out"),
        ({"object": "hex_prism_01", "colour": "red"}, "Extra inputs are not permitted"),
    ):
        response = api.post(reset_path, json=body)
        assert response.status_code == 422 and needle in response.text, response.text

    chosen = api.post(reset_path, json={"object": "hex_prism_00", "object_split": "held_out"})
    assert chosen.status_code == 200, chosen.text
    assert chosen.json()["episode"] == 1  # the refused resets used no episode
    assert api.post(reset_path, json={"seed": 9}).json()["episode"] == 2  # options reset too
    ended = api.post(f"/api/v1/sessions/{session_id}/end").json()
    assert [e["status"] for e in ended["episodes"]] == ["aborted", "aborted", "aborted"]
    assert ended["episodes"][1]["reset_options"]["object_id"] == "hex_prism_00"

    # The recording of episode 1 names the object: its seed and reset options replay it.
    recordings = sorted((server.data_dir / "recordings" / session_id).glob("*.mcap"))
    metas = [read_meta(path) for path in recordings]
    assert metas[1].reset_options == {"object_split": "held_out", "object_id": "hex_prism_00"}
    assert metas[1].extra["target_object"] == "hex_prism_00"
    assert metas[0].reset_options == metas[2].reset_options == {}
    assert metas[2].seed == 9

    server.stop()
    server.start()  # same data directory, same index: the session is now an earlier run's
    detail = api.get(f"/api/v1/sessions/{session_id}").json()
    assert detail["worker"] is None and detail["status"] == "ended"
    assert [(e["index"], e["seed"], e["status"]) for e in detail["episodes"]] == [
        (0, 3, "aborted"), (1, 4, "aborted"), (2, 9, "aborted")]
    # The episode index keeps the choice too (what /episodes filters and exports read).
    assert [e["reset_options"] for e in detail["episodes"]] == [
        {}, {"object_split": "held_out", "object_id": "hex_prism_00"}, {}]
    assert _ids(api.get("/api/v1/sessions", params={"operator": "hist-live"}).json()) == [
        session_id]
    assert api.post(f"/api/v1/sessions/{session_id}/start").status_code == 409

    # The index's episode_start event keeps the options the episode was reset with.
    database = Database.open(_database_url(server.data_dir))
    with database.read() as tx:
        starts = [e.payload for e in list_events(tx, session_id=session_id, kind="episode_start")]
    database.close()
    assert [s.get("reset_options") for s in starts] == [
        {}, {"object_split": "held_out", "object_id": "hex_prism_00"}, {}]
    assert starts[1]["target_object"] == "hex_prism_00"
