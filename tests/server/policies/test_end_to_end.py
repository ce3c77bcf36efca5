"""Policy versions through a real server: a new session runs the version registered before it
(its recording says so), a running one keeps its own; assist-manual hand-overs recorded through
the server train a switcher with `tandem train switcher --from-db`, which registers it; a broken
latest version refuses new sessions with a 503 that names it."""

from __future__ import annotations

import asyncio
import json
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy.orm import Session

from policies.checkpoints import default_checkpoint_path
from policies.switcher.recorded import recorded_switcher_episodes
from protocol.vocabulary import EventKind
from server.cli import main as tandem
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint, shipped_label
from storage.db import (
    Database,
    EpisodeFilter,
    list_episodes,
    list_events,
    register_policy_version,
)
from storage.db.releases import promote_version
from storage.objectstore import ObjectStore
from storage.recording import read_episode, read_events
from tests.server.live_server import LiveServer, api_client, create_session, end_session
from tests.server.operator_socket import OperatorSocket
from tests.server.policies.handover_operator import hand_over_episode

pytestmark = pytest.mark.slow

HAND_OVERS = 3


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("tandem-policies"),
                      {"TANDEM_RECORD_POINTS": "128", "TANDEM_SWITCH_THRESHOLD": "0.85"})
    with live.running():
        yield live


def server_storage(server: LiveServer) -> tuple[Database, ObjectStore]:
    return open_server_storage(f"sqlite:///{server.data_dir / 'tandem.db'}", str(server.data_dir))


async def drive_hand_overs(server: LiveServer, created: dict, episodes: int) -> list[dict]:
    operator = await OperatorSocket.join(server.ws_url, created["id"], created["operator_token"])
    results = []
    for index in range(episodes):
        if index:
            await operator.intent("reset")
        results.append(await hand_over_episode(operator))
    await operator.close()
    return results


def recorded_versions(database: Database, store: ObjectStore, session_id: str, tmp: Path
                      ) -> set[tuple[str | None, str | None]]:
    """The (policy_version, switcher_version) pairs of every step the session recorded."""
    versions = set()
    for key in _recording_keys(database, session_id):
        _, steps, _ = read_episode(store.get_file(key, tmp / key))
        versions |= {(s.policy_version, s.switcher_version) for s in steps}
    return versions


def recorded_events(database: Database, store: ObjectStore, session_id: str, tmp: Path,
                    kind: str) -> list:
    """The `kind` events of every episode the session recorded."""
    events = []
    for key in _recording_keys(database, session_id):
        # By kind: the worker's recordings may still call a control event control_change.
        events += read_events(store.get_file(key, tmp / key), kind=kind)
    return events


def indexed_control_changes(database: Database, session_id: str) -> list:
    """The DB's control events of every episode of the session."""
    with database.read() as tx:
        return [e for r in _session_episodes(tx, session_id)
                for e in list_events(tx, episode_id=r.id, kind=EventKind.CONTROL)]


def _session_episodes(tx: Session, session_id: str) -> list:
    return list_episodes(tx, EpisodeFilter(session_id=uuid.UUID(session_id), limit=None))


def _recording_keys(database: Database, session_id: str) -> list[str]:
    deadline = time.monotonic() + 30
    while True:  # the journal publishes recordings just after the session ended
        with database.read() as tx:
            keys = [r.recording_key for r in _session_episodes(tx, session_id)]
        if keys and all(keys) or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    for key in keys:
        assert key, f"an episode of {session_id} has no recording"
    return keys


def test_versions_reach_sessions_and_recordings_train_the_switcher(
        server: LiveServer, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    database, store = server_storage(server)
    try:
        running = create_session(server, mode="assist-manual")
        grasp = register_checkpoint(database, store, "grasp", default_checkpoint_path("grasp"),
                                    promote=True)
        assert grasp.label == "grasp@1"
        newer = create_session(server, mode="assist-manual", seed=7)
        results = asyncio.run(drive_hand_overs(server, newer, HAND_OVERS))
        assert all(r["requested"] for r in results), results
        for created in (running, newer):
            assert end_session(server, created["id"])["status"] == "ended"

        # The session that was running when grasp@1 appeared kept the shipped policy.
        shipped_grasp, shipped_switcher = (shipped_label(k, default_checkpoint_path(k))
                                           for k in ("grasp", "switcher"))
        assert recorded_versions(database, store, running["id"], tmp_path) == {
            (shipped_grasp, shipped_switcher)}
        assert recorded_versions(database, store, newer["id"], tmp_path) == {
            ("grasp@1", shipped_switcher)}
        # The switcher's threshold is the server's setting, and every control change a
        # recording holds names it beside the versions (in assist-manual the switcher only
        # records its probability).
        changes = recorded_events(database, store, newer["id"], tmp_path, EventKind.CONTROL)
        assert changes and {e.payload.get("switch_threshold") for e in changes} == {0.85}
        # The index's control changes carry the same details as the recording's.
        indexed = indexed_control_changes(database, newer["id"])
        assert len(indexed) >= len(changes)  # + each episode's opening segment
        assert {e.payload.get("switch_threshold") for e in indexed if e.step} == {0.85}
        assert {e.payload["policy_version"] for e in indexed if e.step} == {"grasp@1"}

        # The hand-overs read back from the DB + store, as the switcher's training data: one
        # per episode whose planner found a grasp (it nearly always does from this approach).
        episodes = recorded_switcher_episodes(database, store, task="pick_place")
        assert 2 <= len(episodes) <= HAND_OVERS
        assert all(0 < e.switch_frame < len(e.points) for e in episodes)
        assert {e.episode_id.rsplit("-", 1)[0] for e in episodes} == {newer["id"]}

        out = tmp_path / "checkpoints"
        storage_args = ["--database-url", f"sqlite:///{server.data_dir / 'tandem.db'}",
                        "--object-store-url", str(server.data_dir)]
        # Two epochs on three hand-overs are not a switcher to serve: the gate is opened wide
        # here to test registration itself, and closed below.
        code = tandem(["train", "switcher", "--from-db", "--epochs", "2", "--json",
                       "--max-frame-error", "inf", *storage_args, "--out-dir", str(out)])
        assert code == 0
        with database.read() as tx:
            from storage.db import get_latest_policy_version

            switcher = get_latest_policy_version(tx, "switcher")
            assert switcher is not None and switcher.label == "switcher@1"
            table = switcher.metrics["table_iii"]
            assert set(table) == {"default", "camera_frame", "mean_point", "ee_pose"}
            assert switcher.metrics["data"]["source"] == "storage"
        assert store.get(switcher.checkpoint_key) == (out / "switcher.pt").read_bytes()

        # Under a gate it does not pass, the same training writes its files but registers
        # nothing: sessions keep switcher@1. (With one or two held-out episodes a 2-epoch model
        # can hit every switch frame exactly; no gate >= 0 refuses an error of 0, and the gate
        # itself is covered by test_versions.)
        error = table["default"]["abs_frame_error"]
        if error > 0:
            capsys.readouterr()
            code = tandem(["train", "switcher", "--from-db", "--epochs", "2", "--json",
                           "--max-frame-error", f"{error / 2}", *storage_args,
                           "--out-dir", str(tmp_path / "refused")])
            refused = json.loads(capsys.readouterr().out)
            assert code == 1 and refused["registered"] is None
            assert "above the gate" in refused["not_registered"]
            assert (tmp_path / "refused" / "switcher.pt").is_file()
            with database.read() as tx:
                assert get_latest_policy_version(tx, "switcher").label == "switcher@1"

        # `tandem eval switcher` reads the same held-out recordings back and gives the table the
        # training run registered.
        capsys.readouterr()
        code = tandem(["eval", "switcher", "--json", "--checkpoint-dir", str(out),
                       "--database-url", f"sqlite:///{server.data_dir / 'tandem.db'}",
                       "--object-store-url", str(server.data_dir), "--thresholds", "0.5,0.9"])
        assert code == 0
        report = json.loads(capsys.readouterr().out)
        evaluated = {r["variant"]: r for r in report["rows"]}
        assert evaluated["default"]["abs_frame_error"] == pytest.approx(
            table["default"]["abs_frame_error"], abs=1e-6)
        # Each ablation against the default, episode by episode.
        paired = {d["variant"]: d for d in report["paired_vs_default"]}
        assert set(paired) == {"camera_frame", "mean_point", "ee_pose"}
        for variant, d in paired.items():
            assert d["mean"] == pytest.approx(
                evaluated[variant]["abs_frame_error"] - evaluated["default"]["abs_frame_error"])
            assert d["low"] <= d["mean"] <= d["high"]
        # The sweep of the deployed rule: at 0.9 it is the default row's own figure.
        sweep = report["threshold_sweep"]
        assert [t["threshold"] for t in sweep] == [0.5, 0.9]
        assert sweep[0]["fire_rate"] >= sweep[1]["fire_rate"]
        assert sweep[1]["fire_rate"] == evaluated["default"]["threshold_fire_rate"]

        # A promoted version whose file is gone refuses new sessions, naming it.
        with database.transaction() as tx:
            gone = register_policy_version(tx, kind="grasp",
                                           checkpoint_key="policies/grasp/missing.pt")
            promote_version(tx, "grasp", gone.id, actor="test")
        with api_client(server, timeout=60) as client:
            refused = client.post("/api/v1/sessions", json={"task": "pick_place",
                                                            "mode": "assist-manual"})
        assert refused.status_code == 503
        assert "grasp@2" in refused.json()["detail"]
    finally:
        database.close()


def test_policies_list_marks_what_new_sessions_run(server: LiveServer, capsys) -> None:
    code = tandem(["policies", "list", "--json", "--database-url",
                   f"sqlite:///{server.data_dir / 'tandem.db'}"])
    assert code == 0
    rows = json.loads(capsys.readouterr().out)
    current = {r["kind"]: r["label"] for r in rows if r["current"]}
    assert current["grasp"] == "grasp@2" and current["switcher"] == "switcher@1"
    labels = [r["label"] for r in rows]
    assert labels == [
        shipped_label("grasp", default_checkpoint_path("grasp")), "grasp@1", "grasp@2",
        shipped_label("switcher", default_checkpoint_path("switcher")), "switcher@1",
    ]
    switcher = next(r for r in rows if r["label"] == "switcher@1")
    assert switcher["checkpoint_key"].startswith("policies/switcher/")
    assert "abs_frame_error" in switcher["metrics"]["table_iii"]["default"]
