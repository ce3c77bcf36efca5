"""`tandem collect switcher`: simulated assist-manual operators through a real server, their
hand-overs stored where `tandem train switcher --from-db` reads them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from policies.switcher.features import DEFAULT_CAMERA_POSE
from policies.switcher.recorded import recorded_switcher_episodes
from server.cli import main as tandem
from server.collect import CollectConfig
from server.policies.storage_access import open_server_storage


def test_episodes_are_shared_over_the_operators() -> None:
    assert CollectConfig(episodes=7, concurrency=3).shares() == [3, 2, 2]
    assert CollectConfig(episodes=2, concurrency=4).shares() == [1, 1]
    with pytest.raises(ValueError, match=">= 1"):
        CollectConfig(episodes=0)
    with pytest.raises(ValueError, match="camera jitter"):
        CollectConfig(episodes=1, camera_jitter=1.0)
    # The collection's own habits: press over the object, 0.2 s before the reach ends.
    habits = CollectConfig(episodes=1).habits
    assert (habits.press_at, habits.press_lead_s) == ("object", 0.2)


def test_bad_habits_are_refused_before_a_server_starts(tmp_path: Path, capsys) -> None:
    code = tandem(["collect", "switcher", "--episodes", "1", "--press-lead", "-0.3",
                   "--data-dir", str(tmp_path / "data")])
    assert code == 1
    assert "press_lead_s must be >= 0" in capsys.readouterr().err
    assert not (tmp_path / "data").exists()  # nothing was started or written


@pytest.mark.slow
def test_collected_hand_overs_land_in_the_servers_storage(tmp_path: Path, capsys) -> None:
    data = tmp_path / "data"
    code = tandem(["collect", "switcher", "--episodes", "1", "--patience", "20", "--seed", "3",
                   "--camera-jitter", "0.1", "--data-dir", str(data), "--json"])
    report = json.loads(capsys.readouterr().out)
    assert code == 0, report
    assert report["episodes_run"] == 1 and len(report["sessions"]) == 1
    assert report["run_errors"] == []
    # Every collected episode hands over: the operator presses "grasp" in each, and the
    # collection runs have always stored one per episode (docs/benchmarks-history.md: 140 of
    # 140, 400 of 400). An episode without one is no training example.
    assert report["handed_over"] == report["episodes_run"]
    database, store = open_server_storage(f"sqlite:///{data / 'tandem.db'}", str(data))
    try:
        episodes = recorded_switcher_episodes(database, store, task="pick_place")
    finally:
        database.close()
    # What the index counted as handed over is what the reader finds in the recordings.
    assert len(episodes) == report["handed_over"] == 1
    assert all(0 < e.switch_frame < len(e.points) for e in episodes)
    # The session re-mounted its camera, and the episode says from where the cloud was seen.
    assert all(not np.allclose(e.camera_pose, DEFAULT_CAMERA_POSE) for e in episodes)
