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
    palm_offset_xy: np.ndarray
    """Object centre -> end effector in the horizontal plane, base frame, at yaw 0."""
    height_reference: str
    """``centre``: the end effector goes ``height_offset`` above the object's centre; ``top``:
    above its top (a palm that comes down on the object)."""
    height_offset: float
    min_palm_height: float
    """Lowest end-effector height that keeps the open hand off the table."""
    approach_height: float
    """Pre-grasp hover height above the grasp pose."""
    lift_height: float
    yaw_mode: str
    """``symmetric``: face the object's sides, turning the wrist by at most half a
    ``yaw_period`` (a parallel gripper on a box); ``radial``: point the fingers away from the
    robot's base through the object (a hand reaching out across the table)."""
    yaw_period: float
    preshape: tuple[float, float | None]
    """(finger closure, thumb closure) while approaching; ``None`` thumb = with the fingers."""
    closed: tuple[float, float | None]
    """The posture that holds the object."""
    hand_style: str
    """How a person closes a tracked hand to work this robot's hand (``power`` or ``pinch``)."""

    def grasp_pose(self, object_position: np.ndarray, object_rotation: np.ndarray,
                   ) -> tuple[np.ndarray, np.ndarray]:
        """End-effector (position, rotation) to close the hand on the object."""
        centre = np.asarray(object_position, dtype=np.float64)
        yaw = self._yaw(centre, object_rotation)
        turn = axis_angle_to_matrix(Z, yaw)
        position = centre + turn @ np.array([*self.palm_offset_xy, 0.0])
        base_height = 2.0 * object_half_height(centre) if self.height_reference == "top" \
            else float(centre[2])
        position[2] = max(base_height + self.height_offset, TABLE_Z + self.min_palm_height)
        return position, turn @ self.palm_rotation

    @property
    def open_posture(self) -> tuple[float, float | None]:
        """Fingers open, the thumb where the pre-shape holds it (a release, not a reset)."""
        return 0.0, self.preshape[1]

    def _yaw(self, centre: np.ndarray, object_rotation: np.ndarray) -> float:
        if self.yaw_mode == "radial":
            return float(np.arctan2(centre[1], centre[0]))
        x_axis = np.asarray(object_rotation)[:, 0]
        yaw = float(np.arctan2(x_axis[1], x_axis[0]))
        # The equivalent yaw closest to zero: the operator turns the wrist as little as possible.
        period = self.yaw_period
        return (yaw + period / 2) % period - period / 2


def object_half_height(object_position: np.ndarray) -> float:
    """Half the height of an object resting on the table, as a person estimates it."""
    return max(0.005, float(object_position[2]) - TABLE_Z)


_PANDA_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
# Ability palm frame: +z along the fingers, +y palm normal. Palm down, fingers along +x.
_ABILITY_PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
# What a person judges an object's footprint radius to be when they cannot measure it.
TYPICAL_OBJECT_RADIUS = 0.03

STRATEGIES: dict[str, GraspStrategy] = {
    # Parallel gripper from above: TCP a little below the object's centre, jaws across the box
    # faces; a tracked hand pinches to close it.
    "panda": GraspStrategy(
        robot="panda",
        palm_rotation=_PANDA_DOWN,
        palm_offset_xy=np.zeros(2),
        height_reference="centre",
        height_offset=-0.005,
        min_palm_height=0.015,
        approach_height=0.10,
        lift_height=0.12,
        yaw_mode="symmetric",
        yaw_period=np.pi / 2,
        preshape=(0.0, None),
        closed=(1.0, None),
        hand_style="pinch",
    ),
    # Ability hand: a top-down power grasp as the scripted controller (sim.scripted.grasps) does
    # it — palm down just above the object, fingers pointing away from the robot, the thumb
    # rotated into opposition *before* the approach so it stands behind the object, then the
    # fingers wrap the far side. A tracked hand can pre-shape like that; a trigger cannot
    # (sim.teleop.trigger flexes the fingers while the thumb opposes), so it pre-closes a bit.
    "xarm7_ability": GraspStrategy(
        robot="xarm7_ability",
        palm_rotation=_ABILITY_PALM_DOWN,
        palm_offset_xy=np.array([-(TYPICAL_OBJECT_RADIUS + 0.09), 0.0]),
        height_reference="top",
        height_offset=0.005,
        min_palm_height=0.045,
        approach_height=0.10,
        lift_height=0.12,
        yaw_mode="radial",
        yaw_period=2 * np.pi,
        preshape=(0.1, 0.85),
        closed=(1.0, 0.85),
        hand_style="power",
    ),
}


def get_strategy(robot: str) -> GraspStrategy:
    try:
        return STRATEGIES[robot]
    except KeyError:
        raise SimOperatorError(
            f"the simulated operator has no grasp for robot {robot!r}; known: {', '.join(STRATEGIES)}"
        ) from None
