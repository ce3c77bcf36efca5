"""`AssistController`: what the session loop asks of the assisted modes, one call per concern.

- `switch(points, obs)`: the switcher's probability for this frame (every step) and whether it
  fired (first p > threshold since the episode began or the last hand-back);
- `hand_over(points, obs)`: plan the grasp (once) and start the steppable controller;
- `policy_step(obs)`: the grasp policy's action for this tick, or its outcome;
- `release(...)` / `motion(...)`: the operator gestures that end a held grasp or take over.

Timings of the switcher and the planner are kept so the loop report can show that inference does
not stall the loop. The planner runs synchronously at hand-over: the CVAE's 128 samples plus a
few IK checks take a few milliseconds to tens of milliseconds on this CPU (measured by the
tests and `tandem bench`), under one 50 ms control period at 20 Hz; a longer plan shows as one
late tick in the loop report, not as a held robot.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from policies.errors import NoFeasibleGraspError, PolicyInputError
from policies.geometry import pose7_to_matrix
from policies.grasp.executor import GraspExecutor
from policies.switcher.detector import SwitchDecision, SwitchDetector
from server.worker.assist.gestures import MotionTakeover, ReleaseDetector
from server.worker.assist.grasp_controller import GraspTick, SteppedGrasp
from server.worker.assist.planner import GraspPlanner, PlannedGrasp
from sim.robots.specs import RobotSpec
from sim.teleop.ik import ArmIK
from sim.workcell import Observation

_TIMING_WINDOW = 4096


@dataclass(frozen=True)
class HandOver:
    """The result of a hand-over: the planned grasp, or why there is none."""

    plan: PlannedGrasp | None
    failure: str | None  # "no_candidate" | "bad_input"
    seconds: float


class AssistController:
    def __init__(self, spec: RobotSpec, planner: GraspPlanner,
                 detector: SwitchDetector | None = None, *, grasp_timeout_s: float = 12.0,
                 release: ReleaseDetector | None = None,
                 takeover: MotionTakeover | None = None) -> None:
        self.spec = spec
        self.planner = planner
        self.detector = detector
        self.ik = ArmIK(spec)  # the grasp's own IK: the teleop mapper's keeps its state
        # The session steps the grasp itself: the executor only plans (it has no workcell).
        self._shaper = GraspExecutor.for_planning(spec, ik=self.ik)
        self.grasp_timeout_s = grasp_timeout_s
        self.release_detector = release or ReleaseDetector()
        self.takeover_detector = takeover or MotionTakeover()
        self.grasp: SteppedGrasp | None = None
        self.plan: PlannedGrasp | None = None
        self.switcher_ms: deque[float] = deque(maxlen=_TIMING_WINDOW)
        self.plan_ms: deque[float] = deque(maxlen=_TIMING_WINDOW)

    @property
    def policy_version(self) -> str:
        return self.planner.version

    @property
    def switcher_version(self) -> str | None:
        return self.detector.version if self.detector is not None else None

    def reset(self, camera_pose: np.ndarray | None = None) -> None:
        """A new episode (or a hand-back): the switcher may fire again, nothing is running.
        `camera_pose`: a new episode's 4x4 depth-camera pose in the base frame."""
        if self.detector is not None:
            self.detector.reset(camera_pose)
        self.grasp, self.plan = None, None
        self.release_detector.reset()
        self.takeover_detector.reset()

    # ------------------------------------------------------------------ switcher

    def switch(self, points: np.ndarray | None, obs: Observation, *, streaming: bool
               ) -> SwitchDecision | None:
        """The switcher on this frame. `streaming`: the human drives, so the detector may fire;
        otherwise the probability is only computed (a label), so it cannot fire while the
        arbiter would not listen and then stay silent when it would."""
        if self.detector is None or points is None:  # None: the camera has never seen the object
            return None
        started = time.perf_counter()
        joint_q = np.concatenate([obs.arm_q, obs.hand_q])
        if streaming:
            decision = self.detector.step(points, joint_q, obs.ee_pose)
        else:
            try:
                p = self.detector.probability(np.asarray(points, dtype=np.float64), joint_q,
                                              obs.ee_pose)
            except PolicyInputError:
                p = 0.0  # no visible points: no evidence
            decision = SwitchDecision(-1, p, False, self.detector.fired_at is not None)
        self.switcher_ms.append((time.perf_counter() - started) * 1000.0)
        return decision

    # ------------------------------------------------------------------ grasp

    def hand_over(self, points: np.ndarray | None, obs: Observation, control_dt: float
                  ) -> HandOver:
        """Plan a grasp near where the robot's palm is now and start executing it.

        The operator's hand pose in the robot base frame is where the operator has driven the
        robot's palm (the clutch maps one onto the other), so the planner is given the palm
        pose: the candidate nearest to it is the one the operator was heading for."""
        started = time.perf_counter()
        self.takeover_detector.reset()
        if points is None:
            return HandOver(None, "object_not_visible", time.perf_counter() - started)
        try:
            plan = self.planner.plan(points, pose7_to_matrix(obs.ee_pose), obs.arm_q)
        except NoFeasibleGraspError:
            return HandOver(None, "no_candidate", time.perf_counter() - started)
        except PolicyInputError:
            return HandOver(None, "bad_input", time.perf_counter() - started)
        seconds = time.perf_counter() - started
        self.plan_ms.append(seconds * 1000.0)
        self.plan = plan
        self.grasp = SteppedGrasp(self._shaper, self.ik, plan.grasp, obs, obs.target_object,
                                  control_dt=control_dt, timeout_s=self.grasp_timeout_s)
        return HandOver(plan, None, seconds)

    def policy_step(self, obs: Observation) -> GraspTick:
        if self.grasp is None:
            return GraspTick(None, done=True, reason="not_started")
        return self.grasp.step(obs)

    def end_grasp(self) -> None:
        """Control left the policy (outcome, takeover, hold): stop executing."""
        self.grasp = None
        self.release_detector.reset()
