"""What a hand policy senses after a control step: finger joints, their efforts, fingertip forces.

The joints are the hand's actuated ones, in `RobotSpec.hand_joint_names` (action) order. Efforts
are given for every driven hand joint: the actuated ones, then the coupled ones the controller
drives from them (`RobotSpec.coupled_joints`; the Ability fingers' distal ``_q2``): a finger
that has stopped on an object with its proximal joint at its target still pushes through its
distal joint, so the actuated efforts alone would miss most of the grip. The effort of a joint
is what its position drive pushes with, from PhysX's drive law
``clip(stiffness * (target - q) - damping * qd, +-force_limit)`` with the joint's own drive
gains and the target it is driven to. PhysX does not report the drive force it applied on the
CPU backend (``qf`` is the force a caller adds, not the drive's), so this is the law it applies
evaluated at the end of the step: what a motor's current reading would give on a real hand.

`read_hand_sensing` never raises on a physics glitch: a non-finite joint reading or fingertip
force comes back with ``valid`` False and the reason (see `sim.contact_forces`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from sim.contact_forces import MAX_PLAUSIBLE_FORCE_N, FingertipForces, read_fingertip_forces
from sim.robots.fingertips import Fingertips, fingertips
from sim.robots.specs import get_robot_spec


@dataclass(frozen=True)
class HandSensing:
    """One reading of the hand (arrays in hand-action order; forces in finger order)."""

    q: np.ndarray  # (H,) rad
    qd: np.ndarray  # (H,) rad/s
    effort: np.ndarray  # (H + C,) N·m the drives push with: actuated, then coupled joints
    tips: FingertipForces

    @property
    def valid(self) -> bool:
        """Whether every channel is usable."""
        return self.tips.valid and bool(
            np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))
            and np.all(np.isfinite(self.effort)))

    @property
    def reason(self) -> str | None:
        """Why the reading is not usable (None when it is)."""
        if not self.tips.valid:
            return self.tips.reason
        if not self.valid:
            return "non-finite hand joint reading"
        return None

    @property
    def tip_forces(self) -> np.ndarray:
        """(F,) N: each fingertip's net force magnitude (zeros for an invalid reading)."""
        return self.tips.magnitudes


def drive_efforts(q: np.ndarray, qd: np.ndarray, target: np.ndarray, stiffness: np.ndarray,
                  damping: np.ndarray, force_limit: np.ndarray) -> np.ndarray:
    """The effort of position drives (PhysX's force-mode drive law, clipped to the limit)."""
    raw = stiffness * (target - q) - damping * qd
    return np.clip(raw, -force_limit, force_limit)


class HandSensor:
    """Reads `HandSensing` from one ManiSkill env of a robot with a dexterous hand.

    Build it after every `Workcell.reset` (a reset rebuilds the articulation)."""

    def __init__(self, env: Any, robot: str, limit: float = MAX_PLAUSIBLE_FORCE_N) -> None:
        self.hand: Fingertips = fingertips(robot)
        self._env = env
        self._limit = limit
        articulation = env.agent.robot
        spec = get_robot_spec(robot)
        names = spec.hand_joint_names + tuple(c.name for c in spec.coupled_joints)
        active = [j.name for j in articulation.get_active_joints()]
        self._index = [active.index(n) for n in names]
        self._actuated = len(spec.hand_joint_names)
        self._joints = [articulation.active_joints_map[n]._objs[0] for n in names]
        self._articulation = articulation._objs[0]
        self._stiffness = np.array([j.stiffness for j in self._joints], dtype=np.float64)
        self._damping = np.array([j.damping for j in self._joints], dtype=np.float64)
        self._force_limit = np.array([j.force_limit for j in self._joints], dtype=np.float64)

    def read(self) -> HandSensing:
        """The hand as it is now, after the latest step."""
        q = np.asarray(self._articulation.qpos, dtype=np.float64)[self._index]
        qd = np.asarray(self._articulation.qvel, dtype=np.float64)[self._index]
        target = np.array([float(np.asarray(j.drive_target).reshape(-1)[0])
                           for j in self._joints])
        effort = drive_efforts(q, qd, target, self._stiffness, self._damping, self._force_limit)
        tips = read_fingertip_forces(self._env, self.hand.tip_links, self._limit)
        n = self._actuated
        return HandSensing(q[:n], qd[:n], effort, tips)
