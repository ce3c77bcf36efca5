"""The failure detectors: while the task policy drives, each watches the scene for a sign that
it is failing and names it; the mode hands the robot to the operator with that name as the
trigger's reason (``failure:<reason>``).

Each detector is fed the observation after every policy step and starts afresh whenever the
policy (re)starts (episode start, hand-back): a correction resets what "progress" and "held"
mean, since the human may have put the object anywhere. Their parameters are
`server.worker.autonomy.config.AutonomyConfig`'s.

- `DropDetector` (``object_dropped``): the target was held (lifted, near the hand) and then fell
  back or left the hand, not over its goal (one let go over the goal is a placement).
- `ProgressDetector` (``no_progress``): the target-to-goal distance has not improved for a while.
- `ArmDetector` (``joint_limit``, ``collision``): an arm joint at a limit; or the arm blocked, far
  from its targets for a while. The arm is position-controlled, so a collision shows as an arm
  that does not reach where it is commanded: that needs no contact query of the physics.
- `UncertaintyDetector` (``uncertain``): the ensemble's disagreement above the threshold
  chosen from an intervention budget (`server.worker.autonomy.budget`), several steps running.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from server.worker.autonomy.config import AutonomyConfig
from sim.robots.specs import RobotSpec
from sim.workcell import Observation

OBJECT_DROPPED = "object_dropped"
NO_PROGRESS = "no_progress"
JOINT_LIMIT = "joint_limit"
COLLISION = "collision"
UNCERTAIN = "uncertain"
POLICY_INVALID = "policy_invalid"


def _target(obs: Observation) -> np.ndarray:
    return np.asarray(obs.objects[obs.target_object][:3], dtype=np.float64)


def _goal_distance(obs: Observation, axes: slice = slice(0, 3)) -> float | None:
    """The target's distance from its goal (`axes`: ``slice(0, 2)`` for the horizontal one);
    None for a task without one goal place."""
    if obs.goal_pose is None:
        return None
    return float(np.linalg.norm((_target(obs) - np.asarray(obs.goal_pose[:3]))[axes]))


@dataclass
class DropDetector:
    config: AutonomyConfig
    _rest_z: float | None = None
    _held: bool = False

    def reset(self, obs: Observation) -> None:
        # Where the object rests now is "not lifted", wherever the human left it.
        self._rest_z = float(_target(obs)[2])
        self._held = False

    def update(self, obs: Observation) -> str | None:
        c = self.config
        position = _target(obs)
        if self._rest_z is None:
            self._rest_z = float(position[2])
        height = float(position[2]) - self._rest_z
        to_hand = float(np.linalg.norm(position - np.asarray(obs.ee_pose[:3])))
        if height > c.lift_m and to_hand < c.held_within_m:
            self._held = True
            return None
        if not self._held:
            return None
        over_goal = _goal_distance(obs, slice(0, 2))
        if over_goal is not None and over_goal < c.at_goal_m:
            return None
        if height < c.fallen_below_m or to_hand > c.left_hand_m:
            self._held = False
            return OBJECT_DROPPED
        return None


@dataclass
class ProgressDetector:
    config: AutonomyConfig
    _best: float | None = None
    _since: float = 0.0

    def reset(self, obs: Observation) -> None:
        self._best = _goal_distance(obs)
        self._since = obs.sim_time

    def update(self, obs: Observation) -> str | None:
        distance = _goal_distance(obs)
        if distance is None:
            return None  # a task without one goal place has no distance to improve
        if self._best is None or distance < self._best - self.config.progress_m:
            self._best, self._since = distance, obs.sim_time
            return None
        if obs.sim_time - self._since > self.config.no_progress_s:
            self._since = obs.sim_time  # fire once per stall
            return NO_PROGRESS
        return None


@dataclass
class ArmDetector:
    config: AutonomyConfig
    spec: RobotSpec
    _blocked_since: float | None = None

    def reset(self, obs: Observation) -> None:
        self._blocked_since = None

    def update(self, obs: Observation, arm_target: np.ndarray) -> str | None:
        c, n_arm = self.config, len(self.spec.arm_joint_names)
        q = np.asarray(obs.arm_q, dtype=np.float64)
        low, high = self.spec.action_lower[:n_arm], self.spec.action_upper[:n_arm]
        if np.any(q < low + c.joint_limit_margin) or np.any(q > high - c.joint_limit_margin):
            return JOINT_LIMIT
        error = float(np.max(np.abs(np.asarray(arm_target, dtype=np.float64) - q)))
        if error < c.blocked_error_rad:
            self._blocked_since = None
            return None
        if self._blocked_since is None:
            self._blocked_since = obs.sim_time
        elif obs.sim_time - self._blocked_since >= c.blocked_s:
            self._blocked_since = None
            return COLLISION
        return None


@dataclass
class UncertaintyDetector:
    threshold: float
    steps: int
    _over: int = 0

    def reset(self) -> None:
        self._over = 0

    def update(self, uncertainty: float) -> str | None:
        self._over = self._over + 1 if uncertainty > self.threshold else 0
        if self._over >= self.steps:
            self._over = 0
            return UNCERTAIN
        return None


@dataclass
class FailureDetectors:
    """All of them, in the order a step asks them (the first to fire names the reason)."""

    config: AutonomyConfig
    spec: RobotSpec
    uncertainty_threshold: float
    drop: DropDetector = field(init=False)
    progress: ProgressDetector = field(init=False)
    arm: ArmDetector = field(init=False)
    uncertainty: UncertaintyDetector = field(init=False)

    def __post_init__(self) -> None:
        self.drop = DropDetector(self.config)
        self.progress = ProgressDetector(self.config)
        self.arm = ArmDetector(self.config, self.spec)
        self.uncertainty = UncertaintyDetector(self.uncertainty_threshold,
                                               self.config.uncertain_steps)

    def reset(self, obs: Observation) -> None:
        self.drop.reset(obs)
        self.progress.reset(obs)
        self.arm.reset(obs)
        self.uncertainty.reset()

    def update(self, obs: Observation, arm_target: np.ndarray, uncertainty: float
               ) -> str | None:
        """The reason to hand over after the step that led to `obs`, or None."""
        return (self.drop.update(obs) or self.arm.update(obs, arm_target)
                or self.progress.update(obs) or self.uncertainty.update(uncertainty))
