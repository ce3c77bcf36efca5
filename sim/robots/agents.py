"""ManiSkill agents for Tandem's robots, registered under `RobotSpec.agent_uid`.

Both agents expose a single control mode, `pd_joint_pos`: absolute joint-position targets for
the arm and for the actuated hand/gripper joints, in `RobotSpec` action order. Absolute targets
suit streaming teleoperation: a dropped or late command never accumulates into drift, and the
latest target always wins.

Importing this module imports mani_skill (heavy) and registers the agents; it is idempotent.
"""

from __future__ import annotations

from copy import deepcopy
from pathlib import Path
from typing import ClassVar

import numpy as np
from mani_skill.agents.controllers import PDJointPosControllerConfig, deepcopy_dict
from mani_skill.agents.registration import REGISTERED_AGENTS, register_agent
from mani_skill.agents.robots.panda.panda import Panda
from mani_skill.agents.robots.xarm.xarm7_ability import XArm7Ability

import sim.assets  # noqa: F401  (sets MS_ASSET_DIR before mani_skill is imported)
from sim.robots.controllers import CoupledJointPosControllerConfig
from sim.robots.specs import RobotSpec, get_robot_spec
from sim.robots.urdf_copy import joint_efforts, mimic_free_copy

CONTROL_MODE = "pd_joint_pos"

_XARM = get_robot_spec("xarm7_ability")
_PANDA = get_robot_spec("panda")


def _hand_controller(
    spec: RobotSpec, stiffness: float, damping: float, force_limit: float | None
) -> CoupledJointPosControllerConfig:
    """`force_limit=None`: each joint's URDF effort limit (what the real motor can give)."""
    coupled = {c.name: (c.driver, c.multiplier, c.offset) for c in spec.coupled_joints}
    joint_names = list(spec.hand_joint_names) + list(coupled)
    if force_limit is None:
        force_limit = joint_efforts(Path(spec.urdf_path), joint_names)  # type: ignore[assignment]
    return CoupledJointPosControllerConfig(
        joint_names=joint_names,
        lower=None,
        upper=None,
        stiffness=stiffness,
        damping=damping,
        force_limit=force_limit,
        normalize_action=False,
        actuated=list(spec.hand_joint_names),
        coupled=coupled,
    )


def _arm_controller(
    spec: RobotSpec, stiffness: float, damping: float, force_limit: float
) -> PDJointPosControllerConfig:
    return PDJointPosControllerConfig(
        list(spec.arm_joint_names),
        lower=None,
        upper=None,
        stiffness=stiffness,
        damping=damping,
        force_limit=force_limit,
        normalize_action=False,
    )


def _ability_hand_materials() -> dict:
    fingers = ("thumb", "index", "middle", "ring", "pinky")
    tip = {"material": "front_finger", "patch_radius": 0.05, "min_patch_radius": 0.04}
    skin = {"material": "hand_skin", "patch_radius": 0.03, "min_patch_radius": 0.02}
    # Upstream gives only the distal links a grippy material (and spells the thumb's link
    # "thumnb_L2", so the thumb never got it); the palm and proximal links stay at the scene
    # default of 0.3, and objects then slide out of a closed hand. The real hand is covered in
    # silicone, so every link that touches objects gets a rubbery material.
    links = {f"{f}_L2": dict(tip) for f in fingers}
    links.update({f"{f}_L1": dict(skin) for f in fingers})
    links["thumb_base"] = dict(skin)
    return {
        "_materials": {
            "front_finger": {"static_friction": 2.0, "dynamic_friction": 1.5, "restitution": 0.0},
            "hand_skin": {"static_friction": 1.5, "dynamic_friction": 1.2, "restitution": 0.0},
        },
        "link": links,
    }


# See sim.objects.builder: PhysX's unbounded depenetration speed makes fingers that close onto
# an object fling it away.
MAX_DEPENETRATION_VELOCITY = 1.0


def _limit_depenetration(agent: object) -> None:
    for link in agent.robot.get_links():  # type: ignore[attr-defined]
        for body in link._bodies:
            body.set_max_depenetration_velocity(MAX_DEPENETRATION_VELOCITY)


if _XARM.agent_uid not in REGISTERED_AGENTS:

    @register_agent()
    class TandemXArm7Ability(XArm7Ability):
        """xArm7 + Ability hand without URDF mimic tendons; finger q2 follows q1 in the
        controller."""

        uid = _XARM.agent_uid
        urdf_path = str(mimic_free_copy(Path(_XARM.urdf_path)))
        urdf_config = _ability_hand_materials()
        # Upstream's keyframe ignores the finger coupling; tasks reset to RobotSpec.rest_action.
        keyframes: ClassVar[dict] = {}
        disable_self_collisions = True

        def _after_init(self) -> None:
            super()._after_init()
            _limit_depenetration(self)

        @property
        def _controller_configs(self) -> dict:
            return deepcopy_dict(
                {
                    CONTROL_MODE: {
                        "arm": _arm_controller(_XARM, 1e3, 1e2, 500.0),
                        # Upstream allows 50 N·m per finger, 8x the flexion motors' 6 N·m:
                        # fingers then slap light objects away. We use 6 N·m for every hand
                        # joint, the thumb rotator included (its URDF 1.2 N·m lets a grasped
                        # object push the opposed thumb aside; we model it as holding its angle).
                        "hand": _hand_controller(_XARM, 1e3, 1e2, 6.0),
                    }
                }
            )


if _PANDA.agent_uid not in REGISTERED_AGENTS:

    @register_agent()
    class TandemPanda(Panda):
        """Franka Panda with absolute targets for the arm and one absolute finger target."""

        uid = _PANDA.agent_uid
        urdf_config = deepcopy(Panda.urdf_config)
        keyframes: ClassVar[dict] = {}

        def _after_init(self) -> None:
            super()._after_init()
            _limit_depenetration(self)

        @property
        def _controller_configs(self) -> dict:
            return deepcopy_dict(
                {
                    CONTROL_MODE: {
                        "arm": _arm_controller(_PANDA, 1e3, 1e2, 100.0),
                        "gripper": _hand_controller(_PANDA, 1e3, 1e2, 100.0),
                    }
                }
            )


def full_qpos(spec: RobotSpec, active_joint_names: list[str], action: np.ndarray) -> np.ndarray:
    """All active joint positions (articulation order) that realise `action` (action order).

    Coupled joints get their linkage value, so a reset starts consistent with the controller.
    """
    values = dict(zip(spec.action_joint_names, np.asarray(action, dtype=np.float64), strict=True))
    for joint in spec.coupled_joints:
        values[joint.name] = joint.multiplier * values[joint.driver] + joint.offset
    missing = [n for n in active_joint_names if n not in values]
    if missing:
        raise KeyError(f"no value for joints {missing}")
    return np.array([values[n] for n in active_joint_names], dtype=np.float32)

