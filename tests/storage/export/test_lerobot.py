"""The LeRobot v3.0 export, loaded by the real lerobot LeRobotDataset."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from storage.export.errors import ExportError
from storage.export.lerobot import export_lerobot
from storage.recording import read_episode
from storage.recording.synthetic import synthetic_meta


def test_lerobot_loads_the_export_with_provenance_columns(
        tmp_path: Path, make_recording: Callable[..., Path], lerobot_dataset_class: type) -> None:
    first = make_recording("a", 12, seed=1)
    second = make_recording("b", 9, seed=2, outcome="failed")
    root = tmp_path / "dataset"
    result = export_lerobot([first, second], root, repo_id="tandem/test")
    assert (result.episodes, result.frames, result.fps) == (2, 21, 30)

    dataset = lerobot_dataset_class("tandem/test", root=root)
    assert len(dataset) == 21 and dataset.num_episodes == 2 and dataset.fps == 30

    _, steps, _ = read_episode(second)
    originals = list(steps)
    item = dataset[12 + 4]  # frame 4 of the second episode
    assert item["episode_index"].item() == 1 and item["frame_index"].item() == 4
    np.testing.assert_array_equal(item["observation.state"].numpy(), originals[4].qpos)
    np.testing.assert_array_equal(item["action"].numpy(), originals[4].action)
    assert item["control_source"] == originals[4].control_source
    assert item["intervention"].item() == (originals[4].control_source == "human")
    assert item["task"] == "pick_place"
    assert tuple(item["observation.points"].shape) == (512, 3)
    no_proposal = dataset[12 + 3]
    assert np.isnan(no_proposal["policy_proposal"].numpy()).all()
    assert np.isnan(no_proposal["switch_prob"].item())
    assert dataset[12 + 8]["next.done"].item() and not dataset[12 + 7]["next.done"].item()
    timestamps = [dataset[i]["timestamp"].item() for i in range(12, 21)]
    np.testing.assert_allclose(np.diff(timestamps), 1 / 30, rtol=1e-5)

    # Provenance survives in the episode table, and stats cover the numeric features.
    assert dataset.meta.episodes[1]["tandem/outcome"] == "failed"
    assert dataset.meta.episodes[0]["tandem/episode_id"] == "a"
    stats = dataset.meta.stats
    assert stats["observation.state"]["mean"].shape == (13,)
    assert "control_source" not in stats
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["total_frames"] == 21


def test_delta_timestamps_work_on_the_export(
        tmp_path: Path, make_recording: Callable[..., Path], lerobot_dataset_class: type) -> None:
    root = tmp_path / "dataset"
    export_lerobot([make_recording("a", 10)], root, include_points=False)
    dataset = lerobot_dataset_class("tandem/episodes", root=root,
                                    delta_timestamps={"action": [0.0, 1 / 30, 2 / 30]})
    item = dataset[8]
    assert tuple(item["action"].shape) == (3, 13)
    assert item["action_is_pad"].tolist() == [False, False, True]
    assert "observation.points" not in item


def test_export_refuses_bad_input(tmp_path: Path, make_recording: Callable[..., Path]) -> None:
    recording = make_recording("a", 3)
    with pytest.raises(ExportError, match="no recordings"):
        export_lerobot([], tmp_path / "x")
    with pytest.raises(ExportError, match="repo_id"):
        export_lerobot([recording], tmp_path / "x", repo_id="no-slash")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "file").write_text("x")
    with pytest.raises(ExportError, match="not empty"):
        export_lerobot([recording], tmp_path / "full")
    other = make_recording("b", 3, meta=_other_robot())
    with pytest.raises(ExportError, match="robot"):
        export_lerobot([recording, other], tmp_path / "mixed")


def _other_robot():
    meta = synthetic_meta("b")
    meta.robot = "panda"
    return meta
