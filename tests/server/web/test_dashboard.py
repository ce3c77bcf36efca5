"""The dashboard in headless Chromium against a real server: it logs in with a key (in the URL
fragment, as a link would carry it), lists live sessions, opens a recorded episode's timeline,
whose pixels are the colours of its control sources with the take-over marked, and tags the
episode through its review form, which the REST API then holds."""

from __future__ import annotations

import io
import time
import uuid
from collections.abc import Iterator

import httpx
import pytest
from PIL import Image

from storage.db import (
    Database,
    append_control_segment,
    append_event,
    create_episode,
    create_session,
    finish_episode,
)
from tests.server.live_server import LiveServer, api_client, end_session
from tests.server.live_server import create_session as start_session
from tests.server.web.browser import browser  # noqa: F401  (fixture)

READY_MS = 60_000
COLOURS = {"human": (0x3F, 0xA7, 0xFF), "policy:grasp": (0x2E, 0xC2, 0x7E),
           "human:correction": (0xFF, 0x9F, 0x1C), "hold": (0x7A, 0x7F, 0x87)}
INTERVENTION = (0xFF, 0x4D, 0x4D)


def _episode_with_a_take_over(server: LiveServer) -> uuid.UUID:
    """An assisted episode as the journal indexes one: the human reaches (steps 0-40), the
    grasp policy grasps (40-70), the human takes over by motion (70-100)."""
    with Database.open(f"sqlite:///{server.data_dir / 'tandem.db'}") as db, \
            db.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="panda", mode="assist-manual")
        episode = create_episode(tx, session.id)
        for start, source, trigger in [(0, "human", "manual"), (40, "policy:grasp", "switcher"),
                                       (70, "human:correction", "takeover:motion")]:
            append_control_segment(tx, episode.id, source=source, trigger=trigger,
                                   start_step=start)
        append_event(tx, kind="takeover", session_id=session.id, episode_id=episode.id,
                     step=70, payload={"trigger": "takeover:motion"})
        finish_episode(tx, episode.id, status="succeeded", step_count=100)
        return episode.id


def _open(browser, server: LiveServer, episode_id: object):  # noqa: F811
    page = browser.new_page(viewport={"width": 1000, "height": 1400})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(f"{server.base_url}/web/dashboard#key={server.api_key}&episode={episode_id}")
    page.wait_for_function("window.dashboard.ready || window.dashboard.error", timeout=READY_MS)
    assert page.evaluate("window.dashboard.error") is None, page.evaluate("window.dashboard.error")
    assert "#" not in page.url  # the key left the address bar at once
    return page, errors


def _pixel(image: Image.Image, step: float, steps: int, y: int, dx: int | None = None
           ) -> tuple[int, int, int]:
    """The colour at ``step`` (its middle; or ``dx`` pixels right of its start)."""
    x = int(step / steps * image.width) + dx if dx is not None \
        else int((step + 0.5) / steps * image.width)
    x = min(x, image.width - 1)
    return image.getpixel((x, y))  # type: ignore[return-value]


def _close(colour: tuple[int, int, int], want: tuple[int, int, int]) -> bool:
    return all(abs(a - b) <= 3 for a, b in zip(colour, want, strict=True))


def test_the_timeline_is_coloured_by_source_and_the_review_form_tags(
        browser, live_server: LiveServer) -> None:  # noqa: F811
    episode_id = _episode_with_a_take_over(live_server)
    page, errors = _open(browser, live_server, episode_id)
    try:
        assert page.evaluate("window.dashboard.episode") == str(episode_id)
        shot = Image.open(io.BytesIO(page.locator("#timeline").screenshot())).convert("RGB")
        assert shot.width == 900
        for step, source in ((20, "human"), (55, "policy:grasp"), (85, "human:correction")):
            assert _close(_pixel(shot, step, 100, 26), COLOURS[source]), (step, source)
        # The take-over at step 70 is a red tick through the band.
        assert any(_close(_pixel(shot, 70, 100, 40, dx), INTERVENTION) for dx in range(0, 2))

        page.fill("#review-tags", "dashboard-checked, wobbly")
        page.check("#review-exclude")
        page.fill("#review-reason", "slipped")
        page.click("#review-save")
        page.wait_for_function("window.dashboard.saved === 1", timeout=10_000)
        page.fill("#span-start", "72")
        page.fill("#span-end", "90")
        page.fill("#span-label", "recovery")
        page.click("#span-form button")
        page.wait_for_function("window.dashboard.review.spans.length === 1", timeout=10_000)
        shot = Image.open(io.BytesIO(page.locator("#timeline").screenshot())).convert("RGB")
        assert _close(_pixel(shot, 80, 100, 60), (0xFF, 0xD4, 0x3B))  # the span's band
        assert not _close(_pixel(shot, 20, 100, 60), (0xFF, 0xD4, 0x3B))  # only there
        assert errors == []
    finally:
        page.close()
    with api_client(live_server) as client:
        review = client.get(f"/api/v1/episodes/{episode_id}/review").json()
        listed = client.get("/api/v1/episodes", params={"tags": "wobbly"}).json()["items"]
    assert review["tags"] == ["dashboard-checked", "exclude", "wobbly"]
    assert (review["failure_reason"], [s["label"] for s in review["spans"]]) == ("slipped",
                                                                                ["recovery"])
    assert listed == []  # excluded now: left out of the default selection


@pytest.fixture()
def recorded(live_server: LiveServer) -> Iterator[tuple[dict, str]]:
    """A real session whose first episode has ended (its recording closed) and whose second
    runs."""
    session = start_session(live_server, operator="dash-olga", seed=4)
    try:
        time.sleep(1.5)
        with api_client(live_server, timeout=120) as client:
            client.post(f"/api/v1/sessions/{session['id']}/reset", json={}).raise_for_status()
            deadline = time.monotonic() + 60
            while True:
                items = client.get("/api/v1/episodes", params={
                    "session_id": session["id"], "status": "succeeded,failed,aborted"}
                ).json()["items"]
                if items or time.monotonic() > deadline:
                    break
                time.sleep(0.3)
        assert items, "the first episode did not end"
        yield session, items[0]["id"]
    finally:
        end_session(live_server, session["id"])


def test_a_recorded_episode_and_its_live_session(browser, live_server: LiveServer,  # noqa: F811
                                                 recorded: tuple[dict, str]) -> None:
    session, episode_id = recorded
    page, errors = _open(browser, live_server, episode_id)
    try:
        page.wait_for_selector(f"#live-rows tr[data-session='{session['id']}']", timeout=10_000)
        row = page.inner_text(f"#live-rows tr[data-session='{session['id']}']")
        assert "dash-olga" in row and "pick_place" in row
        detail = httpx.get(f"{live_server.base_url}/api/v1/episodes/{episode_id}",
                           headers=live_server.auth_headers, trust_env=False).json()
        shot = Image.open(io.BytesIO(page.locator("#timeline").screenshot())).convert("RGB")
        steps = detail["steps"]
        for segment in detail["control_segments"]:  # no operator: the recorder's hold
            middle = (segment["start_step"] + (segment["end_step"] or steps)) // 2
            want = COLOURS.get(segment["source"])
            if want is not None and segment["end_step"] - segment["start_step"] > steps // 20:
                assert _close(_pixel(shot, middle, steps, 26), want), segment
        assert page.locator(f"tr.episode[data-episode='{episode_id}']").count() == 1
        assert errors == []
    finally:
        page.close()
