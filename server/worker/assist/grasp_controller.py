"""`SteppedGrasp`: the grasp policy's planned grasp, one action per session loop tick.

The session loop runs at a fixed rate and must stay responsive to a take-over at every tick, so
the grasp cannot be a blocking call like `policies.grasp.executor.GraspExecutor.execute`. It is
the same grasp, though: this controller drives the same `policies.grasp.stepper.GraspRun` that
`execute` drives (the executor's eased plan, settling, the wait at the pre-grasp and the
closed-loop arrival holds), one tick per call, so grasp evaluation (Table II) measures the motion
sessions run. What this controller adds is what only a session needs: a timeout, an IK failure
that ends the grasp instead of the session, and the outcome as a `GraspTick`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from policies.grasp.executor import GraspExecutor
from policies.grasp.hand_pose import HandPose
from policies.grasp.stepper import GraspRun
from server.errors import ServerError
from sim.errors import SimError
from sim.teleop.ik import ArmIK
from sim.workcell import Observation

DEFAULT_TIMEOUT_S = 12.0


class GraspSetupError(ServerError, ValueError):
    """A stepped grasp asked for with arguments it cannot run with (a caller's mistake)."""


@dataclass(frozen=True)
class GraspTick:
    """One tick of the controller: an action to apply, or the outcome once it is over."""

    action: np.ndarray | None
    done: bool = False
    success: bool = False
    reason: str = ""  # lifted | not_lifted | dropped | timeout | ik_failed


class SteppedGrasp:
    """`shaper`'s grasp motion for `grasp`, from the observation `start`, stepped by `step`.

    `shaper` needs only a robot spec (it never touches a workcell); `ik` is the arm IK the grasp
    steps with; `control_dt` must be the shaper's control period, which the plan is timed in."""

    def __init__(self, shaper: GraspExecutor, ik: ArmIK, grasp: HandPose, start: Observation,
                 target_object: str, *, control_dt: float,
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        if not math.isclose(control_dt, shaper.dt, rel_tol=1e-9):
            raise GraspSetupError(f"control_dt {control_dt} s is not the grasp plan's control "
                                  f"period {shaper.dt} s")
        if not (math.isfinite(timeout_s) and timeout_s > 0.0):
            raise GraspSetupError(
                f"timeout_s must be a positive number of seconds, got {timeout_s}")
        self._run = GraspRun(shaper, grasp, start, target_object, ik=ik)
        self.hand_cmd = np.asarray(start.hand_q, dtype=np.float64).copy()
        self._max_steps = int(timeout_s / control_dt)
        self.steps = 0

    @property
    def arm_cmd(self) -> np.ndarray:
        return self._run.command

    @property
    def phase(self) -> str:
        """The phase of the last action sent: transit | approach | close | lift."""
        return self._run.phase

    @property
    def command(self) -> np.ndarray:
        """The last action this controller sent (the robot holds it when control moves on)."""
        return np.concatenate([self.arm_cmd, self.hand_cmd])

    def step(self, obs: Observation) -> GraspTick:
        """The action for this tick, given the observation it acts on; or the outcome."""
        if self.steps >= self._max_steps:
            return GraspTick(None, done=True, reason="timeout")
        try:
            action = self._run.action(obs)
        except SimError:
            return GraspTick(None, done=True, reason="ik_failed")
        if action is None:
            outcome = self._run.judge(obs)
            return GraspTick(None, done=True, success=outcome.success, reason=outcome.reason)
        self.hand_cmd = action[len(self.arm_cmd):].copy()
        self.steps += 1
        return GraspTick(action)
