"""The LeRobot v3.0 export, loaded by the real lerobot LeRobotDataset."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from storage.errors import StorageError
from storage.export.errors import ExportError
from storage.export.lerobot import IncompatibleEpisodesError, export_lerobot
from storage.recording import read_episode
from storage.recording.step import EpisodeMeta, StepRecord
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
    # Without the index's ids (no database behind this export) the recordings' ids stand in.
    assert dataset.meta.episodes[0]["tandem/episode_id"] == "a"
    assert dataset.meta.episodes[0]["tandem/recording_id"] == "a"
    assert item["episode_id"] == "b" and item["target_object"] == "cube"
    assert dataset.meta.episodes[1]["tandem/target_object"] == "cube"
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
    with pytest.raises(ExportError, match="episode ids"):
        export_lerobot([recording], tmp_path / "x", episode_ids=["one", "two"])
    assert not (tmp_path / "x").exists()


def _other_robot(name: str) -> EpisodeMeta:
    meta = synthetic_meta(name, joints=9)
    meta.robot = "panda"
    return meta


def _listing(directory: Path) -> list[str]:
    return sorted(str(p.relative_to(directory)) for p in directory.rglob("*"))


def test_episodes_that_cannot_share_a_dataset_are_refused_before_writing(
        tmp_path: Path, make_recording: Callable[..., Path]) -> None:
    xarm = [make_recording(f"x{i}", 3, seed=i, objects=["cylinder_00", "box"]) for i in range(3)]
    # The odd one out comes last: the check reads every episode before the first is written.
    panda = make_recording("panda", 3, meta=_other_robot("panda"), objects=["cube_01", "box"])
    other_task = make_recording("insert", 3, objects=["can_00", "container"])

    def wider_action(step: StepRecord) -> None:
        step.action = np.zeros(14, np.float32)
        step.policy_proposal = None

    wider = make_recording("wider", 3, objects=["cube_01", "box"], edit=wider_action)
    out = tmp_path / "out"
    out.mkdir()
    before = _listing(tmp_path)
    for odd, reason in ((panda, "robot"), (other_task, "fixtures"), (wider, "action size")):
        with pytest.raises(IncompatibleEpisodesError, match=reason):
            export_lerobot([*xarm, odd], out / "dataset")
        assert _listing(tmp_path) == before, f"{reason}: something was written"


def test_an_export_failing_midway_leaves_nothing_behind(
        tmp_path: Path, make_recording: Callable[..., Path]) -> None:
    good = [make_recording(f"g{i}", 4, seed=i, objects=[f"obj_{i}", "box"]) for i in range(3)]

    def box_vanishes(step: StepRecord) -> None:
        # Its first step is fine (the pre-write check passes); its third drops the box, which
        # only the full read finds, after three episodes were written.
        if step.episode_step == 2:
            del step.object_poses["box"]

    late = make_recording("late", 4, objects=["obj_9", "box"], edit=box_vanishes)
    corrupt = tmp_path / "corrupt.mcap"
    corrupt.write_bytes(good[0].read_bytes()[: good[0].stat().st_size // 2])
    out = tmp_path / "exports"
    out.mkdir()
    (out / "empty").mkdir()  # an empty target is allowed, and must stay as it was on failure
    before = _listing(tmp_path)
    with pytest.raises(ExportError, match="mid-episode"):
        export_lerobot([*good, late], out / "nested" / "dataset")
    assert _listing(tmp_path) == before
    with pytest.raises(StorageError, match="not a readable MCAP"):  # refused before writing
        export_lerobot([*good, corrupt], out / "empty")
    assert _listing(tmp_path) == before

    # And the same selection without the bad episode fills the empty target.
    result = export_lerobot(good, out / "empty", include_points=False)
    assert result.episodes == 3 and (out / "empty" / "meta" / "info.json").is_file()
    assert sorted(p.name for p in out.iterdir()) == ["empty"]  # no staging directory is left


def test_the_task_policys_uncertainty_is_a_column(
        tmp_path: Path, make_recording: Callable[..., Path], lerobot_dataset_class: type) -> None:
    def uncertain(step: StepRecord) -> None:  # autonomy records one; a held step has none
        step.policy_uncertainty = None if step.episode_step == 2 else 0.01 * (step.episode_step + 1)

    recording = make_recording("u", 6, seed=3, edit=uncertain)
    root = tmp_path / "dataset"
    export_lerobot([recording], root, repo_id="tandem/u")
    dataset = lerobot_dataset_class("tandem/u", root=root)
    values = [dataset[i]["policy_uncertainty"].item() for i in range(6)]
    assert np.isnan(values[2])
    np.testing.assert_allclose([v for i, v in enumerate(values) if i != 2],
                               [0.01, 0.02, 0.04, 0.05, 0.06], rtol=1e-6)
    assert dataset.meta.stats["policy_uncertainty"]["max"].item() == pytest.approx(0.06)
