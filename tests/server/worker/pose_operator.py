"""A scripted operator that puts the robot's palm where a test wants it, through the clutch.

The controller is held at the tracking frame's origin, unturned, when the clutch engages;
after that, each target palm pose (robot base frame) is turned into the controller pose that
the clutch maps onto it (`sim.teleop.clutch`: the motion since the engage, aligned to the base
frame). `approach` is the path of the hand-policy trials (`sim.scripted.hand_trial`): up and
over the object with the grasp's orientation, down in front of it, in to the grasp pose.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from scipy.spatial.transform import Rotation

from server.worker.alignment import FRAME_ALIGNMENTS
from server.worker.messages import OperatorSample
from sim.scripted.grasps import Grasp
from sim.scripted.motion import interpolate_pose, make_pose, smoothstep
from tests.server.worker.session_io import Operator


class PoseOperator:
    def __init__(self, operator: Operator, palm_at_engage: np.ndarray, frame: str = "y_up"
                 ) -> None:
        self.operator = operator
        self.palm_0 = np.asarray(palm_at_engage, dtype=np.float64)
        self.alignment = FRAME_ALIGNMENTS[frame]

    def sample(self, palm: np.ndarray, *, trigger: float = 0.0, grip: float = 1.0
               ) -> OperatorSample:
        """The controller sample that drives the palm to `palm` (4x4, base frame)."""
        a = self.alignment
        turn = a.T @ (palm[:3, :3] @ self.palm_0[:3, :3].T) @ a
        position = a.T @ (palm[:3, 3] - self.palm_0[:3, 3])
        x, y, z, w = Rotation.from_matrix(turn).as_quat()
        return self.operator.controller([float(v) for v in position], grip=grip,
                                        trigger=trigger, q=[float(w), float(x), float(y),
                                                            float(z)])


def segment(start: np.ndarray, end: np.ndarray, steps: int, settle: int = 5
            ) -> Iterator[np.ndarray]:
    """Palm poses from `start` to `end` over `steps`, eased, then `settle` steps at `end`."""
    for i in range(1, steps + 1):
        yield interpolate_pose(start, end, smoothstep(i / steps))
    for _ in range(settle):
        yield end


def approach(palm: np.ndarray, grasp: Grasp) -> Iterator[np.ndarray]:
    """The hand-trial approach from `palm` to `grasp.ee_pose` (last pose: the grasp)."""
    rise = make_pose(grasp.ee_pose[:3, :3], np.r_[palm[:2, 3], max(0.25, palm[2, 3])])
    above = grasp.pregrasp.copy()
    above[2, 3] += grasp.approach_height
    waypoints = [(palm, rise, 25), (rise, above, 30), (above, grasp.pregrasp, 25),
                 (grasp.pregrasp, grasp.ee_pose, 20)]
    for start, end, steps in waypoints:
        yield from segment(start, end, steps)


def lifted(palm: np.ndarray, height: float = 0.15) -> np.ndarray:
    up = palm.copy()
    up[2, 3] += height
    return up
