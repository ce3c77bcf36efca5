"""Static description of each Tandem robot, shared by the sim, teleop kinematics and policies.

A `RobotSpec` says everything a caller needs to produce an action without touching the
simulator: which joints the action drives and in which order, their limits, the end-effector
frame, and the control rate. Limits are read from the URDF shipped in the mani-skill wheel, so
they cannot drift from what the simulator enforces. Importing this module is cheap (no
mani_skill, sapien or torch).

Action layout for every robot: ``[arm joint targets..., hand/gripper targets...]``, absolute
joint positions in radians (metres for the panda finger), in the order of `arm_joint_names`
then `hand_joint_names`.
"""

from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from typing import Literal

import numpy as np

from sim.assets import maniskill_robot_asset
from sim.errors import SimError, UnknownRobotError

GripperKind = Literal["ability", "parallel"]

# Ability hand finger linkage: the distal joint follows the proximal one (URDF <mimic> values).
ABILITY_Q2_MULTIPLIER = 1.05851325
ABILITY_Q2_OFFSET = 0.72349796


@dataclass(frozen=True)
class CoupledJoint:
    """A joint the simulator drives from another: q = multiplier * q_driver + offset."""

    name: str
    driver: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class RobotSpec:
    """Everything about one robot that a caller needs to build actions and kinematics."""

    name: str  # Tandem's robot name, e.g. "xarm7_ability"
    agent_uid: str  # ManiSkill agent uid the workcell instantiates
    urdf_path: str  # URDF for Pinocchio (shipped by mani-skill; fine for kinematics)
    base_link: str  # robot base frame: every pose Tandem reports is expressed in it
    ee_link: str  # end-effector frame (palm for the Ability hand, TCP for panda)
    arm_joint_names: tuple[str, ...]
    hand_joint_names: tuple[str, ...]  # actuated hand/gripper joints, in ACTION ORDER
    coupled_joints: tuple[CoupledJoint, ...]  # driven by the sim, never part of the action
    gripper_kind: GripperKind
    action_dim: int
    arm_lower: tuple[float, ...]
    arm_upper: tuple[float, ...]
    arm_velocity_limit: tuple[float, ...]  # rad/s
    hand_lower: tuple[float, ...]
    hand_upper: tuple[float, ...]
    rest_arm_q: tuple[float, ...]  # the pose every task resets to
    rest_hand_q: tuple[float, ...]
    control_hz: float
    sim_hz: float

    def __post_init__(self) -> None:
        n_arm, n_hand = len(self.arm_joint_names), len(self.hand_joint_names)
        if self.action_dim != n_arm + n_hand:
            raise SimError(f"{self.name}: action_dim {self.action_dim} != {n_arm} + {n_hand}")
        for field_name, size in (
            ("arm_lower", n_arm), ("arm_upper", n_arm), ("arm_velocity_limit", n_arm),
            ("rest_arm_q", n_arm), ("hand_lower", n_hand), ("hand_upper", n_hand),
            ("rest_hand_q", n_hand),
        ):
            if len(getattr(self, field_name)) != size:
                raise SimError(f"{self.name}: {field_name} must have {size} entries")

    @property
    def action_joint_names(self) -> tuple[str, ...]:
        """Joint names in action order: arm then hand/gripper."""
        return self.arm_joint_names + self.hand_joint_names

    @property
    def action_lower(self) -> np.ndarray:
        """(action_dim,) lower joint limits in action order."""
        return np.array(self.arm_lower + self.hand_lower, dtype=np.float64)

    @property
    def action_upper(self) -> np.ndarray:
        """(action_dim,) upper joint limits in action order."""
        return np.array(self.arm_upper + self.hand_upper, dtype=np.float64)

    @property
    def rest_action(self) -> np.ndarray:
        """(action_dim,) the action that holds the rest pose."""
        return np.array(self.rest_arm_q + self.rest_hand_q, dtype=np.float64)

    @property
    def control_dt(self) -> float:
        """Seconds per control step."""
        return 1.0 / self.control_hz


@dataclass(frozen=True)
class _UrdfJoint:
    lower: float
    upper: float
    velocity: float


def _read_urdf_joints(urdf_path: str) -> dict[str, _UrdfJoint]:
    root = ET.parse(urdf_path).getroot()
    joints: dict[str, _UrdfJoint] = {}
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        if limit is None or joint.get("type") not in ("revolute", "prismatic"):
            continue
        joints[joint.get("name", "")] = _UrdfJoint(
            float(limit.get("lower", "nan")),
            float(limit.get("upper", "nan")),
            float(limit.get("velocity", "inf")),
        )
    return joints


def _limits(joints: dict[str, _UrdfJoint], names: tuple[str, ...], attr: str) -> tuple[float, ...]:
    return tuple(getattr(joints[n], attr) for n in names)


def _xarm7_ability() -> RobotSpec:
    urdf = str(maniskill_robot_asset("xarm7", "xarm7_ability_right_hand.urdf"))
    joints = _read_urdf_joints(urdf)
    arm = tuple(f"joint{i}" for i in range(1, 8))
    hand = ("thumb_q1", "index_q1", "middle_q1", "ring_q1", "pinky_q1", "thumb_q2")
    coupled = tuple(
        CoupledJoint(f"{f}_q2", f"{f}_q1", ABILITY_Q2_MULTIPLIER, ABILITY_Q2_OFFSET)
        for f in ("index", "middle", "ring", "pinky")
    )
    return RobotSpec(
        name="xarm7_ability",
        agent_uid="tandem_xarm7_ability",
        urdf_path=urdf,
        base_link="link_base",
        ee_link="base",  # the palm: +z along the fingers, +y palm normal
        arm_joint_names=arm,
        hand_joint_names=hand,
        coupled_joints=coupled,
        gripper_kind="ability",
        action_dim=len(arm) + len(hand),
        arm_lower=_limits(joints, arm, "lower"),
        arm_upper=_limits(joints, arm, "upper"),
        arm_velocity_limit=_limits(joints, arm, "velocity"),
        hand_lower=_limits(joints, hand, "lower"),
        hand_upper=_limits(joints, hand, "upper"),
        # Palm pointing down over the table in front of the robot, hand open.
        rest_arm_q=(0.0, -0.4, 0.0, 0.5, 0.0, 0.9, 0.0),
        rest_hand_q=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        control_hz=20.0,
        sim_hz=100.0,
    )


def _panda() -> RobotSpec:
    urdf = str(maniskill_robot_asset("panda", "panda_v2.urdf"))
    joints = _read_urdf_joints(urdf)
    arm = tuple(f"panda_joint{i}" for i in range(1, 8))
    hand = ("panda_finger_joint1",)  # metres per finger; 0 = closed, 0.04 = open
    return RobotSpec(
        name="panda",
        agent_uid="tandem_panda",
        urdf_path=urdf,
        base_link="panda_link0",
        ee_link="panda_hand_tcp",
        arm_joint_names=arm,
        hand_joint_names=hand,
        coupled_joints=(CoupledJoint("panda_finger_joint2", "panda_finger_joint1"),),
        gripper_kind="parallel",
        action_dim=len(arm) + len(hand),
        arm_lower=_limits(joints, arm, "lower"),
        arm_upper=_limits(joints, arm, "upper"),
        arm_velocity_limit=_limits(joints, arm, "velocity"),
        hand_lower=_limits(joints, hand, "lower"),
        hand_upper=_limits(joints, hand, "upper"),
        rest_arm_q=(0.0, np.pi / 8, 0.0, -np.pi * 5 / 8, 0.0, np.pi * 3 / 4, np.pi / 4),
        rest_hand_q=(0.04,),
        control_hz=20.0,
        sim_hz=100.0,
    )


_BUILDERS = {"xarm7_ability": _xarm7_ability, "panda": _panda}
ROBOT_NAMES: tuple[str, ...] = tuple(_BUILDERS)


@functools.cache
def get_robot_spec(name: str) -> RobotSpec:
    """The spec of Tandem robot `name` (one of `ROBOT_NAMES`)."""
    try:
        builder = _BUILDERS[name]
    except KeyError:
        raise UnknownRobotError(
            f"unknown robot {name!r}; known: {', '.join(ROBOT_NAMES)}") from None
    return builder()
