"""The simulator copy of the xArm7 + Ability URDF: no <mimic>, meshes found, cached."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sim.errors import SimError
from sim.robots.specs import get_robot_spec
from sim.robots.urdf_copy import joint_efforts, mimic_free_copy, strip_mimic


def test_copy_has_no_mimic_and_absolute_existing_meshes() -> None:
    source = Path(get_robot_spec("xarm7_ability").urdf_path)
    assert "<mimic" in source.read_text()  # the premise: upstream has them
    copy = mimic_free_copy(source)
    root = ET.parse(copy).getroot()
    assert not list(root.iter("mimic"))
    meshes = [m.get("filename") for m in root.iter("mesh")]
    assert meshes and all(Path(m).is_absolute() and Path(m).exists() for m in meshes)
    source_joints = {j.get("name") for j in ET.parse(source).getroot().iter("joint")}
    assert {j.get("name") for j in root.iter("joint")} == source_joints


def test_copy_is_cached_and_stable() -> None:
    source = Path(get_robot_spec("xarm7_ability").urdf_path)
    first = mimic_free_copy(source)
    assert mimic_free_copy(source) == first
    assert first.read_text() == strip_mimic(source)


def test_unreadable_urdf_is_a_sim_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot><joint")
    with pytest.raises(SimError):
        strip_mimic(broken)


def test_joint_efforts_read_from_the_urdf() -> None:
    spec = get_robot_spec("xarm7_ability")
    assert joint_efforts(Path(spec.urdf_path), ["thumb_q1", "index_q1"]) == [1.2, 6.0]
    with pytest.raises(SimError, match="nope"):
        joint_efforts(Path(spec.urdf_path), ["nope"])
