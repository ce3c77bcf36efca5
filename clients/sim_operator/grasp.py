"""How an operator holds an object with a given robot hand: their learned know-how.

A person who has teleoperated a robot for a while knows where to put its palm relative to an
object so that closing the hand holds it. That is what a :class:`GraspStrategy` encodes — per
robot, never per simulator detail: it takes the object's pose and size *as seen* and returns
where to put the end effector. Object size is read the way a person reads it from the scene:
an object resting on the table (z = 0 in the robot base frame) is twice as tall as its centre
is high.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.rotations import axis_angle_to_matrix

TABLE_Z = 0.0  # the table top in the robot base frame (the robot stands on the table plane)
Z = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class GraspStrategy:
    robot: str
    palm_rotation: np.ndarray
    """End-effector orientation for a grasp (base frame), before the yaw adjustment."""
    palm_offset: np.ndarray
    """Object centre -> end effector, base frame, at yaw 0."""
    min_palm_height: float
    """Lowest end-effector height that keeps the open hand off the table."""
    approach_height: float
    """Pre-grasp hover height above the grasp pose."""
    lift_height: float
    closure: float
    """Hand closure to hold with (1 = fully closed)."""
    hand_style: str
    """How a person closes a tracked hand to work this robot's hand (``power`` or ``pinch``)."""
    yaw_symmetry: float | None
    """Align the hand with the object's yaw modulo this angle (pi/2 for a parallel gripper on a
    box); ``None`` keeps the hand's yaw (a power grasp around any shape)."""

    def grasp_pose(self, object_position: np.ndarray, object_rotation: np.ndarray,
                   ) -> tuple[np.ndarray, np.ndarray]:
        """End-effector (position, rotation) to close the hand on the object."""
        yaw = self._yaw(object_rotation)
        turn = axis_angle_to_matrix(Z, yaw)
        position = np.asarray(object_position, dtype=np.float64) + turn @ self.palm_offset
        position[2] = max(position[2], TABLE_Z + self.min_palm_height)
        return position, turn @ self.palm_rotation

    def _yaw(self, object_rotation: np.ndarray) -> float:
        if self.yaw_symmetry is None:
            return 0.0
        x_axis = np.asarray(object_rotation)[:, 0]
        yaw = float(np.arctan2(x_axis[1], x_axis[0]))
        # The equivalent yaw closest to zero: the operator turns the wrist as little as possible.
        period = self.yaw_symmetry
        return (yaw + period / 2) % period - period / 2


def object_half_height(object_position: np.ndarray) -> float:
    """Half the height of an object resting on the table, as a person estimates it."""
    return max(0.005, float(object_position[2]) - TABLE_Z)


_PANDA_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])

STRATEGIES: dict[str, GraspStrategy] = {
    # Parallel gripper from above: TCP a little below the object's centre, fingers across the
    # box faces, the gripper closed by the trigger.
    "panda": GraspStrategy(
        robot="panda",
        palm_rotation=_PANDA_DOWN,
        palm_offset=np.array([0.0, 0.0, -0.005]),
        min_palm_height=0.015,
        approach_height=0.10,
        lift_height=0.12,
        closure=1.0,
        hand_style="pinch",
        yaw_symmetry=np.pi / 2,
    ),
}


def get_strategy(robot: str) -> GraspStrategy:
    try:
        return STRATEGIES[robot]
    except KeyError:
        raise SimOperatorError(
            f"the simulated operator has no grasp for robot {robot!r}; known: {', '.join(STRATEGIES)}"
        ) from None
