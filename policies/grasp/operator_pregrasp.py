"""Where a human operator's hand is when control passes to the grasp policy.

For the shared-autonomy evaluation (Neural Teleop Table II, "Shared Autonomous") the policy
starts from an operator's pre-grasp instead of the robot's rest pose. Teleoperating the Ability
hand, an operator brings the palm beside the object, facing it from the robot's side, fingers
pointing across and a little down — the way Tandem's grasps are made — but imprecisely: the
heading, the tilt, the distance and the height all vary from one reach to the next.

`style="above"` is the other operator: the one the switcher's simulated approaches model
(`policies.switcher.sim_episodes`), who hovers the palm down over the object's top before handing
over, as an operator would once they know the policy grasps from above.

`style="over"` is the operator of Tandem's sessions (`clients.sim_operator.assisted`,
``press_at="object"``, the default of `tandem eval modes`): they bring the open hand over the
object with the wrist left as it is — the xArm's rest wrist, fingers down and the palm facing
the robot — and press "grasp", since the policy turns the wrist to the grasp it picks anyway.
The hand's grasp point comes over the object's centre and its lowest point stays a few
centimetres clear of the top. `tandem eval grasp --operator` picks the operator (default
``side``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from policies.errors import PolicyConfigError
from policies.grasp.hand_geometry import HAND_KEYPOINTS, PALM_SURFACE_Y

OPERATOR_STYLES = ("side", "above", "over")


@dataclass(frozen=True)
class OperatorPregraspModel:
    """How far, and how sloppily, simulated operators pre-position the hand."""

    backoff: tuple[float, float] = (0.07, 0.13)  # m from the palm face to the object's surface
    heading_noise: float = np.radians(20)  # palm normal's azimuth around the robot->object line
    finger_tilt: tuple[float, float] = (0.0, 0.5)  # fingers below horizontal
    rotation_noise: float = np.radians(8)  # extra random rotation about any axis
    position_noise: float = 0.012  # m per axis
    along_fingers: float = 0.1  # m from the palm origin to where the operator aims the object
    style: str = "side"  # "side": beside the object, facing it; "above": palm down over its top;
    # "over": the open hand over it, the wrist as it is (the sessions' press)
    hover: tuple[float, float] = (0.05, 0.07)  # m from the palm face down to the top ("above")
    over_clearance: tuple[float, float] = (0.04, 0.06)
    """m from the open hand's lowest point down to the object's top ("over"; the sessions'
    operator aims at 5 cm, with tremor and an imprecise reach around it)."""
    grasp_point: tuple[float, float, float] = (-0.01, PALM_SURFACE_Y + 0.025, 0.1)
    """Palm-frame point an "over" operator brings over the object's centre: in front of the palm
    and a little over half-way along the open fingers, where a typical object would sit."""

    def __post_init__(self) -> None:
        if self.style not in OPERATOR_STYLES:
            raise PolicyConfigError(f"unknown operator style {self.style!r}; "
                                    f"use one of {', '.join(OPERATOR_STYLES)}")


def operator_pregrasp(
    points: np.ndarray,
    rng: np.random.Generator,
    model: OperatorPregraspModel = OperatorPregraspModel(),
    wrist: np.ndarray | None = None,
) -> np.ndarray:
    """A 4x4 palm pose (base frame) an operator might hold next to the object cloud `points`;
    `wrist` is the palm's rotation when the reach starts (needed by the "over" operator, who
    leaves it as it is)."""
    if model.style == "above":
        return _above(points, rng, model)
    if model.style == "over":
        if wrist is None:
            raise ValueError("the 'over' operator keeps the wrist as it is: pass wrist")
        return _over(points, rng, model, np.asarray(wrist, dtype=np.float64))
    centre = points.mean(axis=0).astype(np.float64)
    heading = np.arctan2(centre[1], centre[0]) + rng.normal(0.0, model.heading_noise)
    normal = np.array([np.cos(heading), np.sin(heading), 0.0])
    left = np.array([-np.sin(heading), np.cos(heading), 0.0])
    tilt = rng.uniform(*model.finger_tilt)
    fingers = np.cos(tilt) * left + np.sin(tilt) * np.array([0.0, 0.0, -1.0])
    rotation = np.stack([np.cross(normal, fingers), normal, fingers], axis=1)
    wobble = rng.normal(size=3)
    wobble *= rng.normal(0.0, model.rotation_noise) / np.linalg.norm(wobble)
    rotation = Rotation.from_rotvec(wobble).as_matrix() @ rotation
    radius = float(np.max(np.linalg.norm((points - centre)[:, :2], axis=1)))
    distance = PALM_SURFACE_Y + radius + rng.uniform(*model.backoff)
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = (
        centre - rotation[:, 1] * distance - rotation[:, 2] * model.along_fingers
        + rng.normal(0.0, model.position_noise, 3)
    )
    pose[2, 3] = max(pose[2, 3], 0.03)  # an operator keeps the wrist off the table
    return pose


def _above(
    points: np.ndarray, rng: np.random.Generator, model: OperatorPregraspModel
) -> np.ndarray:
    """Palm down over the object's top, fingers pointing away from the robot, sloppily."""
    centre = points.mean(axis=0).astype(np.float64)
    heading = np.arctan2(centre[1], centre[0]) + rng.normal(0.0, model.heading_noise)
    fingers = np.array([np.cos(heading), np.sin(heading), 0.0])
    normal = np.array([0.0, 0.0, -1.0])
    rotation = np.stack([np.cross(normal, fingers), normal, fingers], axis=1)
    wobble = rng.normal(size=3)
    wobble *= rng.normal(0.0, model.rotation_noise) / np.linalg.norm(wobble)
    rotation = Rotation.from_rotvec(wobble).as_matrix() @ rotation
    top = float(points[:, 2].max())
    pose = np.eye(4)
    pose[:3, :3] = rotation
    noise = rng.normal(0.0, model.position_noise, 3)
    pose[:3, 3] = centre - rotation[:, 2] * model.along_fingers + noise
    pose[2, 3] = top + PALM_SURFACE_Y + rng.uniform(*model.hover)
    return pose


def _over(points: np.ndarray, rng: np.random.Generator, model: OperatorPregraspModel,
          wrist: np.ndarray) -> np.ndarray:
    """The open hand over the object's centre, the wrist as it was, sloppily."""
    wobble = rng.normal(size=3)
    wobble *= rng.normal(0.0, model.rotation_noise) / np.linalg.norm(wobble)
    rotation = Rotation.from_rotvec(wobble).as_matrix() @ wrist
    centre = points.mean(axis=0).astype(np.float64)
    noise = rng.normal(0.0, model.position_noise, 3)
    position = centre - rotation @ np.asarray(model.grasp_point) + noise
    lowest = float((position + HAND_KEYPOINTS @ rotation.T)[:, 2].min())
    top = float(points[:, 2].max())
    position[2] += top + rng.uniform(*model.over_clearance) - lowest
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose
