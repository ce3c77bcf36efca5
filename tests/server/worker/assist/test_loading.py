"""Assisted sessions refuse to start without their checkpoints, naming the file and the fix."""

from __future__ import annotations

from pathlib import Path

import pytest

from policies.checkpoints import default_checkpoint_path
from server.policies.versions import shipped_label
from server.worker.assist.loading import (
    PolicyUnavailable,
    load_assist_controller,
    missing_checkpoints,
)
from sim.robots.specs import get_robot_spec


def test_missing_checkpoints_are_named_with_the_train_command(tmp_path: Path) -> None:
    grasp, switcher = tmp_path / "grasp.pt", tmp_path / "switcher.pt"
    message = missing_checkpoints("assist-neural", str(grasp), str(switcher))
    assert message is not None
    assert str(grasp) in message and str(switcher) in message
    assert "`tandem train grasp`" in message and "`tandem train switcher`" in message
    # assist-manual runs without a switcher (it only records its probability when one exists).
    manual = missing_checkpoints("assist-manual", str(grasp), str(switcher))
    assert manual is not None and "switcher" not in manual


def test_loading_fails_with_policy_unavailable_not_a_crash(tmp_path: Path) -> None:
    (tmp_path / "grasp.pt").write_bytes(b"not a checkpoint")
    spec = get_robot_spec("xarm7_ability")
    with pytest.raises(PolicyUnavailable, match="not a readable checkpoint"):
        load_assist_controller("assist-manual", spec, str(tmp_path / "grasp.pt"),
                               str(tmp_path / "none.pt"))
    with pytest.raises(PolicyUnavailable, match="robot 'panda'"):
        load_assist_controller("assist-manual", get_robot_spec("panda"))


def test_steps_record_the_label_the_server_resolved(tmp_path: Path) -> None:

    spec = get_robot_spec("xarm7_ability")
    copy = tmp_path / "grasp.pt"
    copy.write_bytes(default_checkpoint_path("grasp").read_bytes())
    labelled = load_assist_controller("assist-manual", spec, str(copy),
                                      str(default_checkpoint_path("switcher")),
                                      grasp_label="grasp@7", switcher_label="switcher@3")
    assert (labelled.policy_version, labelled.switcher_version) == ("grasp@7", "switcher@3")
    # No label: the shipped file is version 0, any other file names its content hash.
    shipped = load_assist_controller("assist-manual", spec)
    assert shipped.policy_version == shipped_label("grasp", default_checkpoint_path("grasp"))
    assert shipped.switcher_version == shipped_label("switcher",
                                                     default_checkpoint_path("switcher"))
    unlabelled = load_assist_controller("assist-manual", spec, str(copy))
    assert unlabelled.policy_version.startswith("grasp-")


def test_the_switch_threshold_given_is_the_one_the_detector_fires_at() -> None:
    spec = get_robot_spec("xarm7_ability")
    assert load_assist_controller("assist-neural", spec).detector.threshold == 0.9
    calibrated = load_assist_controller("assist-neural", spec, switch_threshold=0.8)
    assert calibrated.detector.threshold == 0.8
    with pytest.raises(ValueError, match="threshold"):
        load_assist_controller("assist-neural", spec, switch_threshold=1.5)
