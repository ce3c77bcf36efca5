"""Where a human operator's hand is when control passes to the grasp policy.

For the shared-autonomy evaluation (Neural Teleop Table II, "Shared Autonomous") the policy
starts from an operator's pre-grasp instead of the robot's rest pose. A person reaching for a
small object on a table brings the palm down over it with the fingers pointing away from the
body; they do it imprecisely. We model that as a palm-down pose `height` above the object's top,
tilted and yawed at random within human-like ranges, with position noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class OperatorPregraspModel:
    """How far, and how sloppily, simulated operators pre-position the hand."""

    height: float = 0.07  # m from the object's top to the palm
    height_noise: float = 0.015
    position_noise: float = 0.012  # m, horizontal, per axis
    yaw_range: float = np.radians(35)  # fingers within this of pointing away from the robot
    tilt_noise: float = np.radians(8)


def operator_pregrasp(
    points: np.ndarray, rng: np.random.Generator, model: OperatorPregraspModel = OperatorPregraspModel()
) -> np.ndarray:
    """A 4x4 palm pose (base frame) an operator might hold above the object cloud `points`."""
    centroid = points.mean(axis=0)
    top = float(points[:, 2].max())
    yaw = rng.uniform(-model.yaw_range, model.yaw_range)
    # Palm down, fingers along +x, then yawed about the vertical and tilted a little.
    palm_down = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    tilt = Rotation.from_rotvec(np.r_[rng.normal(0, model.tilt_noise, 2), 0.0])
    rotation = tilt.as_matrix() @ Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix() @ palm_down
    pose = np.eye(4)
    pose[:3, :3] = rotation
    # The operator centres the hand, not the palm origin, over the object: put the point 8 cm
    # along the fingers above the centroid.
    over = centroid.copy()
    over[:2] += rng.normal(0.0, model.position_noise, 2)
    over[2] = top + model.height + rng.normal(0.0, model.height_noise)
    pose[:3, 3] = over - rotation[:, 2] * 0.08
    return pose
