"""Per-part provenance in the exports: LeRobot frames carry `arm_source` and `hand_source` beside
`control_source`; a ManiSkill trajectory keeps them in its `tandem` group and each episode's
JSON info counts `steps_by_part`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import h5py
import pyarrow.parquet as pq

from protocol.vocabulary import ControlSource
from storage.export.lerobot import export_lerobot
from storage.export.maniskill import export_maniskill
from storage.recording.step import StepRecord

GRIP = range(3, 8)  # the steps on which the hand policy drives the hand


def _copilot(step: StepRecord) -> None:
    step.control_source, step.trigger = ControlSource.HUMAN, "manual"
    if step.episode_step in GRIP:
        step.arm_source, step.hand_source = ControlSource.HUMAN, ControlSource.POLICY_HAND


def test_lerobot_frames_name_each_part(tmp_path: Path, make_recording: Callable[..., Path],
                                       lerobot_dataset_class: type) -> None:
    copilot = make_recording("copilot", 10, edit=_copilot, points=None)
    teleop = make_recording("teleop", 4, points=None)
    root = tmp_path / "dataset"
    export_lerobot([copilot, teleop], root, repo_id="tandem/parts", include_points=False)
    frames = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet").to_pydict()
    hand = ["policy:hand" if i in GRIP else "human" for i in range(10)]
    assert frames["hand_source"][:10] == hand
    assert frames["arm_source"][:10] == ["human"] * 10
    assert frames["control_source"][:10] == ["human"] * 10  # the overall source keeps its word
    # A recording with one source for the whole robot: both parts are that source.
    assert frames["arm_source"][10:] == frames["hand_source"][10:] == frames["control_source"][10:]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["features"]["hand_source"]["dtype"] == "string"

    dataset = lerobot_dataset_class("tandem/parts", root=root)
    assert dataset[4]["hand_source"] == "policy:hand" and dataset[4]["arm_source"] == "human"
    assert "hand_source" not in dataset.meta.stats


def test_maniskill_keeps_the_parts_and_counts_steps_by_part(
        tmp_path: Path, make_recording: Callable[..., Path]) -> None:
    recordings = [make_recording("copilot", 10, edit=_copilot, points=None),
                  make_recording("teleop", 6, points=None)]
    result = export_maniskill(recordings, tmp_path / "parts.h5")
    with h5py.File(result.h5_path) as f:
        assert [v.decode() for v in f["traj_0/tandem/hand_source"][:]] == [
            "policy:hand" if i in GRIP else "human" for i in range(10)]
        assert {v.decode() for v in f["traj_0/tandem/arm_source"][:]} == {"human"}
        teleop = [v.decode() for v in f["traj_1/tandem/control_source"][:]]
        assert [v.decode() for v in f["traj_1/tandem/hand_source"][:]] == teleop
    infos = [e["info"] for e in json.loads(result.json_path.read_text())["episodes"]]
    assert infos[0]["steps_by_part"] == {"arm": {"human": 10},
                                         "hand": {"human": 5, "policy:hand": 5}}
    assert infos[1]["steps_by_part"] == {"arm": {"human": 6}, "hand": {"human": 6}}
