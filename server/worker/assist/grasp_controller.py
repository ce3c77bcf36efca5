"""`SteppedGrasp`: a planned grasp executed one action per control tick.

The session loop runs at a fixed rate and must stay responsive to a take-over at every tick, so
the grasp cannot be a blocking call like `policies.grasp.executor.GraspExecutor.execute`. This
controller follows the same phases with the same `ExecutorConfig` (transit to the pre-grasp via a
point above it, approach along the palm normal, close with the executor's staged finger ramp,
lift, a short hold) but yields them as a plan of per-tick (palm target, hand target) pairs and
judges the outcome the way the executor does: the object rose `success_height` and is near the
palm. The executor's contact guard is not reproduced (its default config leaves it off).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from policies.geometry import interpolate_pose, pose7_to_matrix
from policies.grasp.executor import ExecutorConfig, GraspExecutor
from policies.grasp.hand_pose import HandPose
from sim.errors import SimError
from sim.teleop.ik import ArmIK
from sim.workcell import Observation

DEFAULT_TIMEOUT_S = 12.0


@dataclass(frozen=True)
class GraspTick:
    """One tick of the controller: an action to apply, or the outcome once it is over."""

    action: np.ndarray | None
    done: bool = False
    success: bool = False
    reason: str = ""  # lifted | not_lifted | dropped | timeout | ik_failed


class SteppedGrasp:
    def __init__(self, shaper: GraspExecutor, ik: ArmIK, grasp: HandPose, start: Observation,
                 target_object: str, *, control_dt: float,
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        self.config: ExecutorConfig = shaper.config
        self._shaper = shaper  # only its pure helpers (pre-shape, staged close) are used
        self.ik = ik
        self.grasp = grasp
        self.dt = control_dt
        self.target_object = target_object
        self._start_z = float(start.objects[target_object][2])
        self.arm_cmd = np.asarray(start.arm_q, dtype=np.float64).copy()
        self.hand_cmd = np.asarray(start.hand_q, dtype=np.float64).copy()
        self._max_steps = int(timeout_s / control_dt)
        self.steps = 0
        self.phase = "transit"
        self._plan = self._targets(pose7_to_matrix(start.ee_pose), self.hand_cmd.copy())

    @property
    def command(self) -> np.ndarray:
        """The last action this controller sent (the robot holds it when control moves on)."""
        return np.concatenate([self.arm_cmd, self.hand_cmd])

    def _targets(self, start: np.ndarray, hand_now: np.ndarray
                 ) -> Iterator[tuple[np.ndarray, np.ndarray]]:
        cfg, grasp = self.config, self.grasp
        pregrasp = grasp.pregrasp(cfg.standoff)
        hand_open = self._shaper.preshape(grasp.fingers)
        legs = [(start, pregrasp, 0.0, 1.0)]
        if np.linalg.norm(pregrasp[:3, 3] - start[:3, 3]) >= cfg.direct_transit_distance:
            # Come down onto the pre-grasp rather than sweep through the object on the way.
            above = pregrasp.copy()
            above[2, 3] = max(above[2, 3] + cfg.transit_clearance, start[2, 3])
            legs = [(start, above, 0.0, 1.0), (above, pregrasp, 1.0, 1.0)]
        for a, b, t0, t1 in legs:
            n = max(cfg.transit_min_steps, int(np.ceil(
                np.linalg.norm(b[:3, 3] - a[:3, 3]) / (cfg.transit_speed * self.dt))))
            for i in range(1, n + 1):
                t = t0 + (t1 - t0) * i / n
                yield interpolate_pose(a, b, i / n), (1 - t) * hand_now + t * hand_open
        for _ in range(cfg.settle_steps):
            yield pregrasp, hand_open
        self.phase = "approach"
        for i in range(1, cfg.approach_steps + 1):
            yield interpolate_pose(pregrasp, grasp.wrist, i / cfg.approach_steps), hand_open
        self.phase = "close"
        hand = hand_open
        for i in range(1, cfg.close_steps + cfg.squeeze_steps + 1):
            hand = self._shaper.closing(hand_open, grasp.fingers, min(1.0, i / cfg.close_steps))
            yield grasp.wrist, hand
        self.phase = "lift"
        lifted = grasp.wrist.copy()
        lifted[2, 3] += cfg.lift_height
        for i in range(1, cfg.lift_steps + 1):
            yield interpolate_pose(grasp.wrist, lifted, i / cfg.lift_steps), hand
        for _ in range(cfg.hold_steps):
            yield lifted, hand

    def step(self, obs: Observation) -> GraspTick:
        """The action for this tick, given the observation it acts on; or the outcome."""
        if self.steps >= self._max_steps:
            return GraspTick(None, done=True, reason="timeout")
        target = next(self._plan, None)
        if target is None:
            return self._judge(obs)
        palm, hand = target
        try:
            self.arm_cmd = self.ik.step(self.arm_cmd, palm, self.dt)
        except SimError:
            return GraspTick(None, done=True, reason="ik_failed")
        self.hand_cmd = np.asarray(hand, dtype=np.float64)
        self.steps += 1
        return GraspTick(self.command)

    def _judge(self, obs: Observation) -> GraspTick:
        cfg = self.config
        obj = obs.objects[self.target_object]
        rise = float(obj[2] - self._start_z)
        palm = pose7_to_matrix(obs.ee_pose)[:3, 3]
        in_hand = float(np.linalg.norm(obj[:3] - palm)) < cfg.in_hand_distance
        if rise >= cfg.success_height and in_hand:
            return GraspTick(None, done=True, success=True, reason="lifted")
        return GraspTick(None, done=True, reason="dropped" if rise > 0.01 else "not_lifted")
