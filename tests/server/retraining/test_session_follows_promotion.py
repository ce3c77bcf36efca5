"""A running autonomy session runs a newly promoted task-policy version from its next episode,
with no restart, through a real server: registering alone changes nothing; after the promotion
the episode running goes on with the version it started with, and a later one runs the new
version. Each episode says which version it ran: on every step of its recording, and in its
episode_start event in the index."""

from __future__ import annotations

import time
from pathlib import Path

import httpx
import pytest

from policies.task.checkpoint import default_task_path
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint
from storage.db.releases import promote_version
from storage.recording import read_episode
from tests.server.live_server import LiveServer, api_client, create_session, end_session

pytestmark = pytest.mark.slow  # a server, a simulator worker and five episodes (~40 s)

KIND = "task_pick_place"


def ran(client: httpx.Client, store, session_id: str, tmp: Path) -> list[set[str]]:
    """Per episode of the session, in order: the policy versions its recorded steps ran, and
    the one its indexed episode_start event names."""
    deadline = time.monotonic() + 60
    while True:
        items = client.get("/api/v1/episodes", params={"session_id": session_id,
                                                       "sort": "started_at"}).json()["items"]
        if all(i.get("ended_at") for i in items) or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    out = []
    for n, item in enumerate(items):
        _, steps, _ = read_episode(store.get_file(item["recording_key"], tmp / f"{n}.mcap"))
        started = client.get(f"/api/v1/episodes/{item['id']}/events",
                             params={"kind": "episode_start"}).json()["items"]
        assert len(started) == 1, started
        out.append({s.policy_version for s in steps} | {e["payload"]["policy_version"]
                                                         for e in started})
    return out


def test_a_session_runs_the_promoted_version_from_its_next_episode(tmp_path: Path) -> None:
    live = LiveServer(tmp_path / "server", {"TANDEM_RECORD_POINTS": "0",
                                            "TANDEM_RETRAIN__POLL_S": "0.3",
                                            "TANDEM_RETRAIN__SCHEDULER": "false"})
    with live.running(), api_client(live) as client:
        database, store = open_server_storage(f"sqlite:///{live.data_dir / 'tandem.db'}",
                                              str(live.data_dir))
        try:
            created = create_session(live, mode="autonomy", seed=3)  # episode 0 runs
            session = created["id"]
            registered = register_checkpoint(database, store, KIND,
                                             default_task_path("pick_place"))
            time.sleep(1.0)
            client.post(f"/api/v1/sessions/{session}/reset").raise_for_status()  # 1
            with database.transaction() as tx:
                promote_version(tx, KIND, registered.version_id, actor="test")
            time.sleep(0.5)
            client.post(f"/api/v1/sessions/{session}/reset").raise_for_status()  # 2
            time.sleep(3.0)  # the server's next look (0.3 s) and the worker's load
            client.post(f"/api/v1/sessions/{session}/reset").raise_for_status()  # 3
            time.sleep(0.5)  # every episode takes steps
            client.post(f"/api/v1/sessions/{session}/reset").raise_for_status()  # 4
            time.sleep(0.5)
            end_session(live, session)
            episodes = ran(client, store, session, tmp_path)
        finally:
            database.close()
    assert all(len(versions) == 1 for versions in episodes), episodes  # never mid-episode
    labels = [next(iter(versions)) for versions in episodes]
    shipped = labels[0]
    assert shipped.startswith(f"{KIND}@shipped+")
    assert labels[:2] == [shipped, shipped]  # registered is not promoted
    assert labels[3:] == [registered.label, registered.label]
    switch = labels.index(registered.label)
    assert set(labels[:switch]) == {shipped}  # one switch, at an episode's start
