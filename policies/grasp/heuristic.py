"""The baseline grasp: palm down over the cloud's centroid, fingers wrapped around it.

No learning and no search: the palm comes down on the object's top (the highest cloud point)
with the fingers pointing away from the robot, and all fingers close to one fixed power-grasp
posture. It is the "simple heuristic" Tandem's learned grasp policy is measured against.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.clouds import fixed_size_cloud
from policies.grasp.hand_geometry import PALM_SURFACE_Y
from policies.grasp.hand_pose import HandPose

# Palm frame axes in the base frame: palm normal (+y) straight down, fingers (+z) along +x.
_PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True)
class TopDownConfig:
    """Where the object's centre sits in the palm frame, and the closed finger posture: the
    palm face `gap` above the object's top, the centre 8 cm along the fingers."""

    along_fingers: float = 0.08  # m from the palm origin along the fingers
    gap: float = 0.003  # m between the palm face and the object's top
    lateral: float = 0.0  # m along the palm frame's x (towards the little finger)
    finger_closure: tuple[float, ...] = (-1.8, 1.6, 1.6, 1.6, 1.6, 0.3)  # Ability action order


def top_down_grasp(points: np.ndarray, config: TopDownConfig = TopDownConfig()) -> HandPose:
    """The heuristic grasp for an object cloud (M, 3) in the robot base frame."""
    cloud = fixed_size_cloud(points, max(len(points), 1))
    centroid = cloud.mean(axis=0).astype(np.float64)
    top = float(cloud[:, 2].max())
    grasp_point = np.array(
        [config.lateral, PALM_SURFACE_Y + (top - centroid[2]) + config.gap, config.along_fingers]
    )
    wrist = np.eye(4)
    wrist[:3, :3] = _PALM_DOWN
    wrist[:3, 3] = centroid - _PALM_DOWN @ grasp_point
    return HandPose(wrist, np.asarray(config.finger_closure, dtype=np.float64))
