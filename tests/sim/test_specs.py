"""RobotSpec: action layout, limits read from the URDF, errors."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from sim.errors import SimError, UnknownRobotError
from sim.robots.specs import ROBOT_NAMES, get_robot_spec


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_action_layout_and_limits_are_consistent(name: str) -> None:
    spec = get_robot_spec(name)
    assert spec.action_dim == len(spec.arm_joint_names) + len(spec.hand_joint_names)
    assert spec.action_joint_names == spec.arm_joint_names + spec.hand_joint_names
    assert np.all(spec.action_lower < spec.action_upper)
    rest = spec.rest_action
    assert rest.shape == (spec.action_dim,)
    assert np.all(rest >= spec.action_lower) and np.all(rest <= spec.action_upper)
    assert all(v > 0 for v in spec.arm_velocity_limit)
    assert spec.control_dt == pytest.approx(1.0 / spec.control_hz)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_joints_and_links_exist_in_the_urdf_with_its_limits(name: str) -> None:
    spec = get_robot_spec(name)
    root = ET.parse(spec.urdf_path).getroot()
    joints = {j.get("name"): j for j in root.iter("joint")}
    links = {link.get("name") for link in root.iter("link")}
    assert spec.ee_link in links and spec.base_link in links
    limits = zip(spec.action_joint_names, spec.action_lower, spec.action_upper, strict=True)
    for joint_name, lo, hi in limits:
        limit = joints[joint_name].find("limit")
        assert limit is not None
        assert float(limit.get("lower")) == pytest.approx(lo)
        assert float(limit.get("upper")) == pytest.approx(hi)
    for coupled in spec.coupled_joints:
        assert coupled.name in joints and coupled.driver in spec.hand_joint_names


def test_xarm7_ability_hand_action_order_and_finger_coupling() -> None:
    spec = get_robot_spec("xarm7_ability")
    assert spec.hand_joint_names == (
        "thumb_q1", "index_q1", "middle_q1", "ring_q1", "pinky_q1", "thumb_q2",
    )
    assert spec.ee_link == "base" and spec.gripper_kind == "ability"
    assert spec.action_dim == 13
    for coupled in spec.coupled_joints:
        assert coupled.multiplier == pytest.approx(1.05851325)
        assert coupled.offset == pytest.approx(0.72349796)


def test_panda_has_one_gripper_value() -> None:
    spec = get_robot_spec("panda")
    assert spec.hand_joint_names == ("panda_finger_joint1",)
    assert spec.ee_link == "panda_hand_tcp" and spec.gripper_kind == "parallel"
    assert spec.action_dim == 8


def test_unknown_robot_is_a_sim_error_naming_the_known_ones() -> None:
    with pytest.raises(UnknownRobotError, match="xarm7_ability") as info:
        get_robot_spec("ur5")
    assert isinstance(info.value, SimError)
