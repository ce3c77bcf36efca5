"""``tandem export`` / ``tandem view`` end to end: SQLite index, local store, real recordings.

(They test ``server/commands/export.py`` and ``view.py``; they live beside the exporters they
drive.)
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import h5py
import pytest

from server.cli import main
from storage.db import (
    Database,
    create_episode,
    create_session,
    finish_episode,
    sqlite_url_for,
    upgrade_database,
)
from storage.objectstore import LocalObjectStore


@pytest.fixture
def data_dir(tmp_path: Path, make_recording: Callable[..., Path]) -> Path:
    """A data dir with three finished episodes (two succeeded, one failed) and one running."""
    directory = tmp_path / "data"
    directory.mkdir()
    url = sqlite_url_for(directory)
    upgrade_database(url)
    store = LocalObjectStore(directory)
    with Database.open(url) as database, database.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="shared")
        for name, status in (("a", "succeeded"), ("b", "failed"), ("c", "succeeded")):
            key = f"recordings/{session.id}/{name}.mcap"
            store.put_file(key, make_recording(name, 6, outcome=status))
            episode = create_episode(tx, session.id, seed=7, recording_key=key)
            finish_episode(tx, episode.id, status=status, step_count=6)
        create_episode(tx, session.id, seed=8)  # still running: never exported
    return directory


def test_export_lerobot_selects_with_episode_filters(tmp_path: Path, data_dir: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "lerobot"
    assert main(["export", "lerobot", str(out), "--data-dir", str(data_dir),
                 "--status", "succeeded", "--no-points"]) == 0
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2 and info["total_frames"] == 12
    assert "observation.points" not in info["features"]
    assert "2 episodes" in capsys.readouterr().out


def test_export_maniskill_of_all_finished_episodes(tmp_path: Path, data_dir: Path) -> None:
    out = tmp_path / "ms" / "episodes.h5"
    assert main(["export", "maniskill", str(out), "--data-dir", str(data_dir)]) == 0
    with h5py.File(out) as f:
        assert sorted(f) == ["traj_0", "traj_1", "traj_2"]
    episodes = json.loads(out.with_suffix(".json").read_text())["episodes"]
    assert sorted(e["info"]["outcome"] for e in episodes) == ["failed", "succeeded", "succeeded"]


def test_export_reports_bad_filters_and_empty_selections(
        tmp_path: Path, data_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", "lerobot", str(tmp_path / "x"), "--data-dir", str(data_dir),
                 "--status", "exploded"]) == 1
    assert "status" in capsys.readouterr().err
    assert main(["export", "lerobot", str(tmp_path / "y"), "--data-dir", str(data_dir),
                 "--task", "stack"]) == 1
    assert "no episode" in capsys.readouterr().err


def test_view_writes_an_rrd_without_a_display(tmp_path: Path, data_dir: Path,
                                              make_recording: Callable[..., Path],
                                              monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    recording = make_recording("standalone", 4)
    assert main(["view", str(recording)]) == 0
    assert (tmp_path / "standalone.rrd").stat().st_size > 0
    with Database.open(sqlite_url_for(data_dir)) as database, database.read() as tx:
        from storage.db import list_episodes

        episode_id = next(str(e.id) for e in list_episodes(tx) if e.recording_key)
    out = tmp_path / "by-id.rrd"
    assert main(["view", episode_id, "--data-dir", str(data_dir), "--out", str(out)]) == 0
    assert out.stat().st_size > 0
    assert main(["view", "00000000-0000-0000-0000-000000000000",
                 "--data-dir", str(data_dir)]) == 1
