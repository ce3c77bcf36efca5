"""How an operator holds an object with a given robot hand: their learned know-how.

A person who has teleoperated a robot for a while knows where to put its hand relative to an
object so that closing it holds the object, and from which side to come in. That is what a
:class:`GraspStrategy` encodes — per robot, never per simulator detail: it takes the object's
pose *as seen* and returns where to put the end effector, and the posture to hold the hand in.
Sizes are judged as a person judges them: an object resting on the table (z = 0 in the robot
base frame) is twice as tall as its centre is high; its width is guessed (``TYPICAL_RADIUS``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from protocol.rotations import axis_angle_to_matrix

TABLE_Z = 0.0  # the table top in the robot base frame (the robot stands on the table plane)
Z = np.array([0.0, 0.0, 1.0])
TYPICAL_RADIUS = 0.025
"""What a person takes a hand-sized object's footprint radius to be without measuring it."""

Posture = tuple[float, float | None]
"""(finger closure, thumb closure) in [0, 1]; ``None`` thumb: it moves with the fingers."""
Y = np.array([0.0, 1.0, 0.0])


@dataclass(frozen=True)
class TopGrip:
    """A cage grip from above, sized by eye: the palm comes down on the object's top, pitched so
    the fingers point forward and down, and the fingers close only part-way, so their tips cage
    the far side against the opposed thumb. What a practised operator of the Ability hand has
    learnt (the family the grasp synthesis found to lift, ``policies.grasp.synthesis``): pitch
    the fingers steeply over a low object and hardly at all over a tall one, and put the palm
    just on the top. Tall and low are judged from the object's centre height."""

    pitch_low: float = 0.8
    """Fingers below the horizontal over an object of ``low_half_height`` or lower (rad)."""
    pitch_tall: float = 0.15
    """... over one of ``tall_half_height`` or taller; linear in between."""
    low_half_height: float = 0.02
    tall_half_height: float = 0.04
    palm_surface: float = 0.025
    """The palm's inner face along the palm normal (end-effector frame)."""
    palm_gap: float = 0.004
    """How far above the object's top the palm face stops."""

    def pitch(self, half_height: float) -> float:
        share = np.clip((half_height - self.low_half_height)
                        / (self.tall_half_height - self.low_half_height), 0.0, 1.0)
        return float(self.pitch_low + share * (self.pitch_tall - self.pitch_low))

    def palm_to_centre(self, half_height: float, palm_normal: np.ndarray) -> float:
        """Distance from the palm face's plane to the object's centre along the palm normal: the
        palm on the top of an upright object of `half_height` and the typical radius."""
        down = abs(float(palm_normal[2]))
        sideways = float(np.sqrt(max(0.0, 1.0 - down * down)))
        return self.palm_surface + self.palm_gap + half_height * down + TYPICAL_RADIUS * sideways


@dataclass(frozen=True)
class GraspStrategy:
    robot: str
    palm_rotation: np.ndarray
    """End-effector orientation at the grasp (base frame) for an object straight ahead."""
    centre_in_hand: np.ndarray
    """Where the object's centre sits in the end-effector frame when the hand closes."""
    low_points: tuple[np.ndarray, ...]
    """Points of the open hand (end-effector frame) that must stay above ``min_height``."""
    min_height: float
    approach_axis: np.ndarray
    """End-effector axis the hand moves along into the grasp (the palm normal for a side grasp,
    the approach axis of a top-down gripper)."""
    backoff: float
    """Pre-grasp distance back along ``approach_axis``; 0 = come straight down onto the grasp."""
    approach_height: float
    """Hover height above the pre-grasp before coming down to it."""
    lift_height: float
    yaw_mode: str
    """``radial``: turn with the direction from the robot's base to the object (a hand reaching
    out across the table); ``symmetric``: face the object's sides, turning the wrist by at most
    half a ``yaw_period`` (a parallel gripper on a box)."""
    yaw_period: float
    hand_preshape: Posture
    """Posture of a tracked hand on the way in."""
    trigger_preshape: float
    """Trigger held on the way in (a controller cannot move the thumb on its own)."""
    hand_closed: Posture
    hand_open: Posture
    """Posture of a tracked hand to release (fingers open; the thumb may stay put)."""
    hand_style: str
    """How a person closes a tracked hand to work this robot's hand (``power`` or ``pinch``)."""
    trigger_closed: float = 1.0
    """Trigger held to close the hand on an object (a controller's cage grip: part-way)."""
    top_grip: TopGrip | None = None
    """Set: the grasp is a top cage grip pitched and sized by the object's height, with
    ``palm_rotation`` the palm down and fingers forward before the pitch; ``centre_in_hand`` is
    then the grasp centre for a typical object (where a hover holds it)."""

    def grasp_pose(self, object_position: np.ndarray, object_rotation: np.ndarray,
                   ) -> tuple[np.ndarray, np.ndarray]:
        """End-effector (position, rotation) at which to close the hand on the object."""
        centre = np.asarray(object_position, dtype=np.float64)
        yaw = axis_angle_to_matrix(Z, self._yaw(centre, object_rotation))
        if self.top_grip is None:
            rotation = yaw @ self.palm_rotation
            position, lowest = self._centred_on(centre, rotation)
        else:
            half = object_half_height(centre)
            rotation = yaw @ axis_angle_to_matrix(Y, self.top_grip.pitch(half)) @ self.palm_rotation
            in_hand = self.centre_in_hand.copy()
            in_hand[1] = self.top_grip.palm_to_centre(half, rotation[:, 1])
            position, lowest = self._centred_on(centre, rotation, in_hand)
        position[2] += max(0.0, TABLE_Z + self.min_height - lowest)
        return position, rotation

    def hover_over(self, object_position: np.ndarray, rotation: np.ndarray,
                   clearance: float) -> np.ndarray:
        """End-effector position that holds the open hand over an object with the wrist turned
        as it is (``rotation``): the hand's grasp centre straight above the object's centre, and
        the lowest open-hand point ``clearance`` above the object's top."""
        centre = np.asarray(object_position, dtype=np.float64)
        position, lowest = self._centred_on(centre, np.asarray(rotation, dtype=np.float64))
        position[2] += TABLE_Z + 2.0 * object_half_height(centre) + clearance - lowest
        return position

    def _centred_on(self, centre: np.ndarray, rotation: np.ndarray,
                    in_hand: np.ndarray | None = None) -> tuple[np.ndarray, float]:
        """End-effector position with the hand's grasp centre (``in_hand``, default
        ``centre_in_hand``) at ``centre``, and the height of the open hand's lowest point there."""
        position = centre - rotation @ (self.centre_in_hand if in_hand is None else in_hand)
        lowest = min(float((position + rotation @ point)[2]) for point in self.low_points)
        return position, lowest

    def pregrasp(self, grasp_position: np.ndarray, grasp_rotation: np.ndarray) -> np.ndarray:
        """Where the hand starts its straight move into the grasp."""
        return grasp_position - self.backoff * (grasp_rotation @ self.approach_axis)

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


# Palm frame: +z along the fingers, +y palm normal, thumb on -x. Palm facing down, fingers
# pointing away from the robot (+x), thumb on the robot's left (+y).
_ABILITY_PALM_DOWN_FINGERS_FORWARD = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


_PANDA_DOWN = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
_ABILITY_PALM_SURFACE = 0.025  # the palm's inner face, along the palm normal
_ABILITY_OPEN_FINGERTIPS = (np.array([-0.03, 0.0, 0.173]), np.array([0.034, 0.0, 0.168]))

STRATEGIES: dict[str, GraspStrategy] = {
    # Parallel gripper from above: TCP a little below the object's centre, jaws across the box
    # faces; a tracked hand pinches to close it.
    "panda": GraspStrategy(
        robot="panda",
        palm_rotation=_PANDA_DOWN,
        centre_in_hand=np.array([0.0, 0.0, -0.005]),
        low_points=(np.zeros(3),),
        min_height=0.015,
        approach_axis=np.array([0.0, 0.0, 1.0]),
        backoff=0.0,
        approach_height=0.10,
        lift_height=0.12,
        yaw_mode="symmetric",
        yaw_period=np.pi / 2,
        hand_preshape=(0.0, None),
        trigger_preshape=0.0,
        hand_closed=(1.0, None),
        hand_open=(0.0, None),
        hand_style="pinch",
    ),
    # Ability hand: a top cage grip (`TopGrip`): come down along the palm normal onto the
    # object's top with the thumb already opposed like a post on the near side, fingers
    # heading away from the robot, then flex the fingers about 1 rad (closure 0.6 through the
    # retargeter) so their tips cage the far side. A side power grasp, which this strategy used
    # before, lifted 4/21 held-out trials with privileged poses
    # (docs/benchmarks-history.md, Table II).
    "xarm7_ability": GraspStrategy(
        robot="xarm7_ability",
        palm_rotation=_ABILITY_PALM_DOWN_FINGERS_FORWARD,
        centre_in_hand=np.array(
            [-0.01, _ABILITY_PALM_SURFACE + TYPICAL_RADIUS, TYPICAL_RADIUS + 0.075]),
        low_points=_ABILITY_OPEN_FINGERTIPS,
        min_height=-0.02,  # the little finger may brush the table: it is compliant
        approach_axis=np.array([0.0, 1.0, 0.0]),
        backoff=0.08,
        approach_height=0.06,
        lift_height=0.12,
        yaw_mode="radial",
        yaw_period=2 * np.pi,
        hand_preshape=(0.1, 0.85),
        trigger_preshape=0.3,
        hand_closed=(0.6, 0.85),
        hand_open=(0.0, 0.85),
        hand_style="power",
        # Through `sim.teleop.trigger`: fingers ~1 rad, thumb opposed and flexed 0.3 rad.
        trigger_closed=0.6,
        top_grip=TopGrip(palm_surface=_ABILITY_PALM_SURFACE),
    ),
}


def get_strategy(robot: str) -> GraspStrategy:
    try:
        return STRATEGIES[robot]
    except KeyError:
        raise SimOperatorError(
            f"the simulated operator has no grasp for robot {robot!r}; "
            f"known: {', '.join(STRATEGIES)}"
        ) from None
