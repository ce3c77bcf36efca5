"""Controller-only hand control: an analogue trigger in [0, 1] -> hand/gripper joint targets.

Without finger tracking the operator still needs to grasp. The trigger drives a one-parameter
family of postures from open (0) to a power grasp (1).

Ability hand. Interpolating all joints together would swing the thumb across the palm while the
fingers close, so the thumb tip would meet the index finger instead of the object. The joints are
staged instead (each moves linearly, monotonically, over its own slice of trigger travel):

- thumb opposition (`thumb_q1`, 0 -> -1.6 rad) over the first half: the thumb rotates from beside
  the palm to face the fingers while the hand is still mostly open;
- the four fingers (`*_q1`, 0 -> 1.7 rad) over the whole travel, so a light press already shows;
- thumb flexion (`thumb_q2`, 0 -> 0.9 rad) over the last 60%: the thumb wraps over the object (or
  the curled index and middle fingers) after the fingers have closed around it.

In the closed posture the thumb tip sits ~6 cm in front of the palm above the curled fingers,
where a power grasp puts it. With an object in the hand the position-controlled fingers stop on
it and the remaining error becomes grip force.

Panda. The trigger closes the parallel gripper linearly: 0 = open (0.04 m per finger), 1 = shut.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.robots.specs import RobotSpec, get_robot_spec
from sim.teleop.errors import TeleopError


@dataclass(frozen=True)
class JointRamp:
    """One joint goes linearly from `open_q` to `closed_q` while the trigger goes start -> end."""

    joint: str
    open_q: float
    closed_q: float
    start: float = 0.0
    end: float = 1.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.start < self.end <= 1.0:
            raise TeleopError(
                f"{self.joint}: need 0 <= start < end <= 1, got {self.start}, {self.end}")

    def value(self, trigger: float) -> float:
        share = min(1.0, max(0.0, (trigger - self.start) / (self.end - self.start)))
        return self.open_q + share * (self.closed_q - self.open_q)


ABILITY_POWER_GRASP: tuple[JointRamp, ...] = (
    JointRamp("thumb_q1", 0.0, -1.6, 0.0, 0.5),
    JointRamp("index_q1", 0.0, 1.7),
    JointRamp("middle_q1", 0.0, 1.7),
    JointRamp("ring_q1", 0.0, 1.7),
    JointRamp("pinky_q1", 0.0, 1.7),
    JointRamp("thumb_q2", 0.0, 0.9, 0.4, 1.0),
)


class TriggerMapping:
    """Maps a trigger value to the robot's hand/gripper joint targets (action order)."""

    def __init__(self, spec: RobotSpec, ramps: tuple[JointRamp, ...]) -> None:
        by_joint = {ramp.joint: ramp for ramp in ramps}
        if set(by_joint) != set(spec.hand_joint_names) or len(ramps) != len(by_joint):
            raise TeleopError(
                f"{spec.name}: need exactly one ramp per hand joint {spec.hand_joint_names}, "
                f"got {[ramp.joint for ramp in ramps]}"
            )
        lower, upper = np.asarray(spec.hand_lower), np.asarray(spec.hand_upper)
        self.spec = spec
        self.joint_names: tuple[str, ...] = spec.hand_joint_names
        self._ramps = tuple(by_joint[name] for name in self.joint_names)
        for i, ramp in enumerate(self._ramps):
            for q in (ramp.open_q, ramp.closed_q):
                if not lower[i] - 1e-9 <= q <= upper[i] + 1e-9:
                    raise TeleopError(f"{ramp.joint}: {q} is outside [{lower[i]}, {upper[i]}]")

    @classmethod
    def for_robot(cls, robot: str) -> TriggerMapping:
        """Open -> power grasp on the Ability hand; open -> shut on a parallel gripper."""
        spec = get_robot_spec(robot)
        if spec.gripper_kind == "ability":
            return cls(spec, ABILITY_POWER_GRASP)
        if spec.gripper_kind == "parallel":
            ramps = tuple(
                JointRamp(name, upper, lower)
                for name, lower, upper in zip(
                    spec.hand_joint_names, spec.hand_lower, spec.hand_upper, strict=True)
            )
            return cls(spec, ramps)
        raise TeleopError(f"no trigger mapping for gripper kind {spec.gripper_kind!r}")

    def hand_q(self, trigger: float) -> np.ndarray:
        """Hand joint targets for `trigger` in [0, 1] (0 = open, 1 = closed)."""
        value = float(trigger)
        if not np.isfinite(value):
            raise TeleopError(f"trigger must be a finite number in [0, 1], got {trigger}")
        # Analogue triggers report a hair outside [0, 1] after calibration drift; clamp those.
        if not -0.05 <= value <= 1.05:
            raise TeleopError(f"trigger must be in [0, 1], got {trigger}")
        value = min(1.0, max(0.0, value))
        return np.array([ramp.value(value) for ramp in self._ramps])
