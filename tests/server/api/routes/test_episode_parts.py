"""The episode detail names each segment's arm and hand sources and counts steps per body part
(`steps_by_part`) beside `steps_by_source`; the list's `control_source` filter finds a part's
source; all against a real `tandem serve`, with the rows written into its index."""

from __future__ import annotations

import uuid
from collections.abc import Iterator

import httpx
import pytest

from protocol.vocabulary import BodyPart, ControlSource
from storage.db import (
    Database,
    append_control_segment,
    create_episode,
    create_session,
    finish_episode,
    register_policy_version,
)
from tests.server.live_server import LiveServer, api_client


@pytest.fixture()
def api(live_server: LiveServer) -> Iterator[httpx.Client]:
    with api_client(live_server) as client:
        yield client


def _copilot_episode(server: LiveServer) -> tuple[uuid.UUID, uuid.UUID]:
    """A copilot-like episode as the journal indexes one: hold, the human's reach, the hand
    policy's grip under the human's arm, a hold of the arm with the grip kept, the release."""
    with Database.open(f"sqlite:///{server.data_dir / 'tandem.db'}") as db, \
            db.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="teleop")
        episode = create_episode(tx, session.id)
        for start, source, trigger, arm, hand in [
                (0, "hold", "failure:no_input", None, None),
                (5, "human", "manual", None, None),
                (25, "human", "manual", "human", "policy:hand"),
                (55, "hold", "failure:stale_input", "hold", "policy:hand"),
                (65, "human", "manual", None, None)]:
            append_control_segment(tx, episode.id, source=source, trigger=trigger,
                                   start_step=start, arm_source=arm, hand_source=hand)
        finish_episode(tx, episode.id, status="succeeded", step_count=80)
        return session.id, episode.id


def test_the_detail_shows_each_part_and_counts_steps_by_part(api: httpx.Client,
                                                              live_server: LiveServer) -> None:
    session_id, episode_id = _copilot_episode(live_server)
    detail = api.get(f"/api/v1/episodes/{episode_id}").json()
    segments = [(s["source"], s["arm_source"], s["hand_source"], s["start_step"], s["end_step"])
                for s in detail["control_segments"]]
    assert segments == [("hold", "hold", "hold", 0, 5), ("human", "human", "human", 5, 25),
                        ("human", "human", "policy:hand", 25, 55),
                        ("hold", "hold", "policy:hand", 55, 65),
                        ("human", "human", "human", 65, 80)]
    # steps_by_source keeps its meaning: the overall source (the hand policy drove no step's
    # whole robot); steps_by_part says who drove each part.
    assert detail["steps_by_source"] == {"hold": 15, "human": 65}
    assert detail["steps_by_part"] == {"arm": {"hold": 15, "human": 65},
                                       "hand": {"hold": 5, "human": 35, "policy:hand": 40}}

    def listed(source: str) -> list[str]:
        page = api.get("/api/v1/episodes", params={"session_id": str(session_id),
                                                   "control_source": source}).json()
        return [item["id"] for item in page["items"]]

    assert listed("policy:hand") == [str(episode_id)]  # a part's source matches too
    assert listed("human") == [str(episode_id)]
    assert listed("policy:grasp") == []


def test_the_schema_states_the_part_fields(api: httpx.Client) -> None:
    components = api.get("/openapi.json").json()["components"]["schemas"]
    segment = components["ControlSegmentOut"]["properties"]
    for field in ("arm_source", "hand_source"):
        assert segment[field]["$ref"] == "#/components/schemas/ControlSource"
        assert field in components["ControlSegmentOut"]["required"]
    assert components["ControlSource"]["enum"] == list(ControlSource)
    by_part = components["EpisodeDetail"]["properties"]["steps_by_part"]
    assert by_part["propertyNames"] == {"$ref": "#/components/schemas/BodyPart"}
    assert components["BodyPart"]["enum"] == list(BodyPart)


def test_the_detail_names_the_version_that_drove_each_policy_segment(
        api: httpx.Client, live_server: LiveServer) -> None:
    with Database.open(f"sqlite:///{live_server.data_dir / 'tandem.db'}") as db, \
            db.transaction() as tx:
        version = register_policy_version(tx, kind="task_pick_place", checkpoint_key="k.pt")
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="autonomy")
        episode = create_episode(tx, session.id)
        append_control_segment(tx, episode.id, source="policy:task", trigger="manual",
                               start_step=0, policy_version_id=version.id)
        append_control_segment(tx, episode.id, source="human:correction",
                               trigger="takeover:button", start_step=40)
        finish_episode(tx, episode.id, status="succeeded", step_count=90)
        version_id, episode_id = str(version.id), episode.id
    detail = api.get(f"/api/v1/episodes/{episode_id}").json()
    assert [(s["source"], s["policy_version_id"]) for s in detail["control_segments"]] == [
        ("policy:task", version_id), ("human:correction", None)]
