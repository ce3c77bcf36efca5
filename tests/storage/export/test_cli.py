"""``tandem export`` / ``tandem view`` end to end: SQLite index, local store, real recordings.

(They test ``server/commands/export.py`` and ``view.py``; they live beside the exporters they
drive.)
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pytest

from server.cli import main
from storage.db import (
    Database,
    create_episode,
    create_session,
    finish_episode,
    get_episode,
    list_control_segments,
    sqlite_url_for,
    upgrade_database,
)
from storage.objectstore import LocalObjectStore
from storage.reconcile import reconcile_episode
from storage.recording import iter_steps
from storage.recording.provenance import read_provenance
from storage.recording.step import is_intervention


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


#: (control_source, trigger) pairs the recorder accepts: every control source of the contract.
CONTROL = [("human", "manual"), ("policy:grasp", "switcher"), ("human:correction",
           "takeover:button"), ("policy:task", "manual"), ("hold", "manual")]
#: pick_place draws its target per episode; "box" is the task's fixture.
TARGETS = ["cylinder_00", "capsule_02", "mug_01", "cube_03"]


def test_export_lerobot_of_many_pick_place_objects_loads_frame_by_frame(
        tmp_path: Path, make_recording: Callable[..., Path], lerobot_dataset_class: type) -> None:
    """Twelve episodes, four target objects: one dataset, every frame checked against its file."""
    directory = tmp_path / "data"
    directory.mkdir()
    url = sqlite_url_for(directory)
    upgrade_database(url)
    store = LocalObjectStore(directory)
    recorded: dict[str, tuple[Path, str]] = {}  # index id -> (recording, target object)
    with Database.open(url) as database, database.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="shared")
        for i in range(12):
            target = TARGETS[i % len(TARGETS)]
            # Rotated and cut so that episodes differ in who drove when.
            sources = (CONTROL[i % 5:] + CONTROL[:i % 5])[: 2 + i % 4]
            status = "failed" if i % 5 == 4 else "succeeded"
            path = make_recording(f"{session.id}-{i:04d}", 5 + i % 4, seed=i, outcome=status,
                                  objects=[target, "box"], sources=sources)
            key = f"recordings/{session.id}/{path.name}"
            store.put_file(key, path)
            episode = create_episode(tx, session.id, seed=i, recording_key=key)
            finish_episode(tx, episode.id, status=status, step_count=5 + i % 4)
            # As the server does once a file is closed: the index's segments are the file's runs.
            reconcile_episode(tx, episode.id, read_provenance(path))
            recorded[str(episode.id)] = (path, target)

    out = tmp_path / "lerobot"
    assert main(["export", "lerobot", str(out), "--data-dir", str(directory),
                 "--repo-id", "tandem/pick_place"]) == 0
    dataset = lerobot_dataset_class("tandem/pick_place", root=out)
    assert dataset.num_episodes == 12
    names = dataset.features["observation.environment_state"]["names"]
    assert names[:7] == [f"target.{a}" for a in ("x", "y", "z", "qw", "qx", "qy", "qz")]
    assert names[7] == "box.x" and len(names) == 14

    seen: set[str] = set()
    index = 0
    with Database.open(url) as database, database.read() as tx:
        for episode_index in range(dataset.num_episodes):
            row = dataset.meta.episodes[episode_index]
            episode_id = row["tandem/episode_id"]
            path, target = recorded[episode_id]
            assert str(get_episode(tx, episode_id).id) == episode_id  # joins back to the index
            assert row["tandem/recording_id"] == path.stem  # <session>-<index>, kept too
            assert row["tandem/target_object"] == target
            steps = list(iter_steps(path))
            assert row["length"] == len(steps) == get_episode(tx, episode_id).step_count
            segments = list_control_segments(tx, episode_id)
            # Who drove each frame, by the index: the segment [start, end) that holds it.
            by_index = {step: str(s.source) for s in segments
                        for step in range(s.start_step, s.end_step)}
            assert row["tandem/intervention_frames"] == sum(
                is_intervention(s.control_source) for s in steps)
            for frame, step in enumerate(steps):
                item = dataset[index]
                index += 1
                assert item["episode_index"].item() == episode_index
                assert item["frame_index"].item() == frame
                assert item["episode_id"] == episode_id
                assert item["control_source"] == step.control_source == by_index[frame]
                assert item["trigger"] == step.trigger
                assert item["intervention"].item() == is_intervention(by_index[frame])
                assert item["target_object"] == target
                state = item["observation.environment_state"].numpy()
                np.testing.assert_array_equal(state[:7], step.object_poses[target])
                np.testing.assert_array_equal(state[7:], step.object_poses["box"])
            seen.add(target)
    assert index == len(dataset)  # every frame was visited
    assert seen == set(TARGETS)
    sources = {dataset[i]["control_source"] for i in range(len(dataset))}
    assert sources == {source for source, _ in CONTROL}


def test_export_lerobot_refuses_two_robots_and_writes_nothing(
        tmp_path: Path, data_dir: Path, make_recording: Callable[..., Path],
        capsys: pytest.CaptureFixture[str]) -> None:
    from storage.recording.synthetic import synthetic_meta

    meta = synthetic_meta("panda-0000", joints=9)
    meta.robot = "panda"
    url = sqlite_url_for(data_dir)
    with Database.open(url) as database, database.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="panda", mode="shared")
        key = f"recordings/{session.id}/panda-0000.mcap"
        LocalObjectStore(data_dir).put_file(key, make_recording("panda-0000", 4, meta=meta))
        episode = create_episode(tx, session.id, seed=1, recording_key=key)
        finish_episode(tx, episode.id, status="succeeded", step_count=4)
    out = tmp_path / "exports" / "mixed"
    assert main(["export", "lerobot", str(out), "--data-dir", str(data_dir)]) == 1
    assert "robot" in capsys.readouterr().err
    assert not (tmp_path / "exports").exists()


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
