"""The admins' REST through a real `tandem serve` and its real index: review (tags, note,
failure reason, spans) and the filters over it, quality flags computed when a real recording
closes, the recording and export downloads, cursor pages, statistics, listings and the live
sessions."""

from __future__ import annotations

import io
import time
import uuid
import zipfile
from collections.abc import Iterator

import httpx
import pytest

from storage.db import (
    Database,
    append_control_segment,
    create_episode,
    create_session,
    ensure_operator,
    finish_episode,
    register_policy_version,
)
from storage.db.types import utc_now
from tests.server.live_server import LiveServer, api_client, end_session
from tests.server.live_server import create_session as start_session


@pytest.fixture()
def api(live_server: LiveServer) -> Iterator[httpx.Client]:
    with api_client(live_server) as client:
        yield client


@pytest.fixture(scope="module")
def keys(live_server: LiveServer) -> dict[str, dict[str, str]]:
    out = {}
    with api_client(live_server) as client:
        for role in ("operator", "trainer"):
            made = client.post("/api/v1/keys", json={"name": f"review-{role}", "role": role})
            assert made.status_code == 201, made.text
            out[role] = {"Authorization": f"Bearer {made.json()['key']}"}
    return out


def _indexed_session(server: LiveServer, operator: str, episodes: int
                     ) -> tuple[list[str], str]:
    """A session of ``operator`` with ``episodes`` finished episodes written into the server's
    index as the journal writes them: episode i has 10 steps, the grasp policy (a registered
    version) on the first 4 and a human take-over after, and succeeds when i is even."""
    with Database.open(f"sqlite:///{server.data_dir / 'tandem.db'}") as db, \
            db.transaction() as tx:
        person = ensure_operator(tx, operator)
        session = create_session(tx, task="stack", robot="panda", mode="assist-manual",
                                 operator_id=person.id)
        grasp = register_policy_version(tx, kind=f"grasp-{uuid.uuid4().hex[:8]}",
                                        checkpoint_key="g.pt")
        ids = []
        for index in range(episodes):
            episode = create_episode(tx, session.id)
            append_control_segment(tx, episode.id, source="policy:grasp", trigger="switcher",
                                   start_step=0, policy_version_id=grasp.id)
            append_control_segment(tx, episode.id, source="human", trigger="takeover:motion",
                                   start_step=4)
            finish_episode(tx, episode.id, status="succeeded" if index % 2 == 0 else "failed",
                           step_count=10, ended_at=utc_now())
            ids.append(str(episode.id))
        return ids, grasp.label


def _listed(api: httpx.Client, **params: str | int | float) -> list[str]:
    response = api.get("/api/v1/episodes", params={"limit": 1000, **params})
    assert response.status_code == 200, response.text
    return [item["id"] for item in response.json()["items"]]


def test_review_tags_filter_the_lists_and_exclude_is_left_out_by_default(
        api: httpx.Client, live_server: LiveServer, keys: dict[str, dict[str, str]]) -> None:
    (first, second, third), _ = _indexed_session(live_server, "rita", 3)
    body = {"tags": ["exclude", "wobbly"], "note": "slips at the lift",
            "failure_reason": "grasp_slip"}
    assert api.put(f"/api/v1/episodes/{first}/review", json=body,
                   headers=keys["operator"]).status_code == 403
    saved = api.put(f"/api/v1/episodes/{first}/review", json=body, headers=keys["trainer"])
    assert saved.status_code == 200, saved.text
    review = saved.json()
    assert (review["tags"], review["excluded"], review["updated_by"]) == (
        ["exclude", "wobbly"], True, "review-trainer")
    span = api.post(f"/api/v1/episodes/{second}/spans", headers=keys["trainer"],
                    json={"start_step": 2, "end_step": 6, "label": "slip"})
    assert span.status_code == 201, span.text
    assert [s["label"] for s in api.get(f"/api/v1/episodes/{second}/review").json()["spans"]
            ] == ["slip"]
    assert api.delete(f"/api/v1/episodes/{second}/spans/{span.json()['id']}",
                      headers=keys["trainer"]).status_code == 204

    mine = {"operator": "rita", "sort": "started_at"}
    assert _listed(api, **mine) == [second, third]  # excluded: omitted by default
    assert _listed(api, **mine, excluded="include") == [first, second, third]
    assert _listed(api, **mine, excluded="only") == [first]
    assert _listed(api, **mine, excluded="include", tags="wobbly") == [first]
    assert _listed(api, **mine, excluded="include", failure_reason="grasp_slip") == [first]
    item = api.get("/api/v1/episodes", params={**mine, "excluded": "include"}).json()["items"][0]
    assert item["tags"] == ["exclude", "wobbly"]
    # The session's own record keeps every episode, the excluded one too.
    detail = api.get(f"/api/v1/sessions/{item['session_id']}").json()
    assert len(detail["episodes"]) == 3


def test_control_filters_cursor_pages_and_statistics(api: httpx.Client,
                                                     live_server: LiveServer) -> None:
    ids, version = _indexed_session(live_server, "cursor-carl", 7)
    assert version in [v["label"] for v in api.get("/api/v1/policy-versions").json()["items"]]
    assert _listed(api, operator="cursor-carl", policy_version=version, sort="started_at") == ids
    assert _listed(api, operator="cursor-carl", min_interventions=2) == []
    assert len(_listed(api, operator="cursor-carl", min_human_share=0.6,
                       max_human_share=0.6)) == 7

    seen, cursor = [], None
    while True:
        params: dict[str, str | int] = {"operator": "cursor-carl", "limit": 3}
        if cursor:
            params["cursor"] = cursor
        page = api.get("/api/v1/episodes", params=params).json()
        seen += [item["id"] for item in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == ids[::-1]  # newest first, each once

    stats = api.get("/api/v1/stats", params={"operator": "cursor-carl",
                                             "group_by": "policy_version"})
    assert stats.status_code == 200, stats.text
    (group,) = stats.json()["groups"]
    assert (group["key"], group["episodes"], group["succeeded"]) == (version, 7, 4)
    assert group["human_share"] == pytest.approx(0.6)
    assert group["interventions_per_episode"] == {"takeover:motion": 1.0}
    by_operator = api.get("/api/v1/stats", params={"group_by": "operator"}).json()["groups"]
    assert "cursor-carl" in [g["key"] for g in by_operator]
    assert "cursor-carl" in [o["name"] for o in api.get("/api/v1/operators").json()["items"]]


@pytest.mark.parametrize(("path", "params", "where"), [
    ("/api/v1/episodes", {"tags": "Not A Tag"}, "tags"),
    ("/api/v1/episodes", {"cursor": "bm90IGEgY3Vyc29y"}, "cursor"),
    ("/api/v1/episodes", {"min_human_share": "0.8", "max_human_share": "0.2"}, "max_human_share"),
    ("/api/v1/episodes", {"policy_version": "grasp"}, "policy_version"),
    ("/api/v1/episodes", {"excluded": "sometimes"}, "excluded"),
    ("/api/v1/episodes", {"quality_flags": "sleepy"}, "quality_flags"),
    ("/api/v1/stats", {"group_by": "weather"}, "group_by"),
    ("/api/v1/policy-versions", {"kind": "Bad Kind"}, "kind"),
])
def test_bad_parameters_are_422_of_the_one_shape(api: httpx.Client, path: str,
                                                 params: dict[str, str], where: str) -> None:
    response = api.get(path, params=params)
    assert response.status_code == 422, response.text
    body = response.json()
    assert set(body) == {"detail", "errors"} and where in response.text


def test_roles_of_the_admin_routes(api: httpx.Client, keys: dict[str, dict[str, str]]) -> None:
    for path in ("/api/v1/stats", "/api/v1/operators", "/api/v1/devices", "/api/v1/live",
                 "/api/v1/policy-versions", "/api/v1/datasets", "/api/v1/training-runs"):
        assert api.get(path, headers=keys["operator"]).status_code == 403, path
        assert api.get(path, headers=keys["trainer"]).status_code == 200, path


def _wait(what: str, check: object, timeout: float = 60) -> object:
    deadline = time.monotonic() + timeout
    while True:
        value = check()  # type: ignore[operator]
        if value:
            return value
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.3)


def test_a_recorded_episode_is_assessed_downloaded_exported_and_live(
        api: httpx.Client, live_server: LiveServer) -> None:
    session = start_session(live_server, operator="downloader", seed=3)
    try:
        live = _wait("the live session's state", lambda: next(
            (s for s in api.get("/api/v1/live").json()["items"]
             if s["id"] == session["id"] and s["control_source"] is not None), None))
        assert live["control_source"] is not None and live["operator"] == "downloader"  # type: ignore[index]
        time.sleep(4.5)  # nobody drives: the arm holds still longer than motionless_s (3 s)
        assert api.post(f"/api/v1/sessions/{session['id']}/reset", json={}).status_code == 200
        episode = _wait("the first episode to end", lambda: next(
            (e for e in api.get("/api/v1/episodes", params={"session_id": session["id"],
                                                            "sort": "started_at"}
                                ).json()["items"] if e["status"] != "running"), None))
        episode_id = episode["id"]  # type: ignore[index]
        review = _wait("the quality flags", lambda: (lambda r: r if r["quality_stats"] else None)(
            api.get(f"/api/v1/episodes/{episode_id}/review").json()))
        assert review["quality_stats"]["steps"] > 10  # type: ignore[index]
        assert set(review["quality_thresholds"]) >= {"motionless_s", "jerk_rad"}  # type: ignore[index]
        flags = {f["flag"]: f for f in review["quality_flags"]}  # type: ignore[index]
        assert "motionless" in flags, review
        assert flags["motionless"]["worst"] >= 3.0
        assert "input_gap" not in flags  # no person drove: no one waited for input
        listed = _listed(api, session_id=session["id"], quality_flags="motionless",
                         status="succeeded,failed,aborted")
        assert listed == [episode_id]

        recording = api.get(f"/api/v1/episodes/{episode_id}/recording")
        assert recording.status_code == 200, recording.text
        assert recording.content.startswith(b"\x89MCAP")
        stored = live_server.data_dir / episode["recording_key"]  # type: ignore[index]
        assert recording.content == stored.read_bytes()

        exported = api.get(f"/api/v1/episodes/{episode_id}/export/maniskill", timeout=120)
        assert exported.status_code == 200, exported.text
        names = zipfile.ZipFile(io.BytesIO(exported.content)).namelist()
        assert f"{episode_id}.h5" in names and f"{episode_id}.json" in names
        lerobot = api.get(f"/api/v1/episodes/{episode_id}/export/lerobot", timeout=300)
        assert lerobot.status_code == 200, lerobot.text
        assert "meta/info.json" in zipfile.ZipFile(io.BytesIO(lerobot.content)).namelist()
        rerun = api.get(f"/api/v1/episodes/{episode_id}/export/rerun", timeout=120)
        assert rerun.status_code == 200, rerun.text
        assert rerun.headers["content-type"] == "application/octet-stream"
        assert rerun.content[:4] == b"RRF2"  # a rerun recording file

        running = next(e for e in api.get("/api/v1/episodes", params={
            "session_id": session["id"]}).json()["items"] if e["status"] == "running")
        refused = api.get(f"/api/v1/episodes/{running['id']}/recording")
        assert refused.status_code == 409 and "still running" in refused.json()["detail"]
    finally:
        end_session(live_server, session["id"])


def test_sessions_page_by_cursor_and_filter_by_creation_time(api: httpx.Client,
                                                             live_server: LiveServer) -> None:
    from datetime import UTC, datetime, timedelta

    t0 = datetime(2026, 3, 1, tzinfo=UTC)
    with Database.open(f"sqlite:///{live_server.data_dir / 'tandem.db'}") as db, \
            db.transaction() as tx:
        person = ensure_operator(tx, "sess-sam")
        ids = []
        for minute in range(5):
            row = create_session(tx, task="stack", robot="panda", mode="teleop",
                                 operator_id=person.id)
            row.created_at = t0 + timedelta(minutes=minute // 2)  # ties: broken by id
            ids.append(str(row.id))
    everything = [s["id"] for s in api.get("/api/v1/sessions", params={
        "operator": "sess-sam", "limit": 50}).json()["items"]]
    assert sorted(everything) == sorted(ids)
    seen, cursor = [], None
    while True:
        params: dict[str, str | int] = {"operator": "sess-sam", "limit": 2}
        if cursor:
            params["cursor"] = cursor
        page = api.get("/api/v1/sessions", params=params).json()
        seen += [s["id"] for s in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            break
    assert seen == everything  # the same order, each once
    window = api.get("/api/v1/sessions", params={
        "operator": "sess-sam", "created_after": "2026-03-01T00:01:00Z",
        "created_before": "2026-03-01T00:02:00Z"}).json()["items"]
    assert len(window) == 2
    for bad in ({"cursor": "bm9wZQ"}, {"created_after": "2026-03-02T00:00:00Z",
                                       "created_before": "2026-03-01T00:00:00Z"}):
        refused = api.get("/api/v1/sessions", params=bad)
        assert refused.status_code == 422 and set(refused.json()) == {"detail", "errors"}
