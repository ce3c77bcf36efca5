"""`ScriptedController`: a privileged pick-and-place state machine that solves every task.

It reads privileged state (object poses, the task's goal pose, the object's mesh) from the
`Workcell` and produces absolute joint targets through engineer B's differential IK
(`sim.teleop.ik.ArmIK`). The same sequence solves all three tasks — they differ only in where
the object goes (`Observation.goal_pose`): grasp, lift, carry above the goal, lower, release,
retreat. Its purpose is to prove each task feasible and its success signal reachable; it is
also a baseline "policy" for tests of the rest of the system.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from sim.errors import SimError
from sim.scripted.grasps import (
    AbilityGraspParams,
    AbilityTopGraspParams,
    Grasp,
    ability_grasp,
    parallel_grasp,
)
from sim.scripted.motion import interpolate_pose, make_pose, pose7_to_matrix, smoothstep
from sim.workcell import Observation, Workcell


@dataclass(frozen=True)
class Timing:
    """Control steps per phase (20 Hz: 20 steps = 1 s)."""

    rise: int = 25
    above: int = 30
    descend: int = 25
    approach: int = 20
    close: int = 25
    lift: int = 25
    carry: int = 40
    lower: int = 25
    release: int = 15
    retreat: int = 20
    settle: int = 5


@dataclass
class _Phase:
    name: str
    start: np.ndarray  # 4x4 EE pose
    end: np.ndarray
    hand_start: np.ndarray
    hand_end: np.ndarray
    steps: int
    elapsed: int = 0


PHASES = (
    "rise", "above", "descend", "approach", "close", "lift", "carry", "lower", "release",
    "retreat", "done",
)


@dataclass
class ScriptedController:
    """Call `act(obs)` once per control step after `Workcell.reset`; it returns the action."""

    workcell: Workcell
    timing: Timing = field(default_factory=Timing)
    ability_params: AbilityGraspParams = field(default_factory=AbilityGraspParams)
    ability_top_params: AbilityTopGraspParams = field(default_factory=AbilityTopGraspParams)
    safe_height: float = 0.25  # m above the table for rotating the hand in free space
    lift_height: float = 0.15  # m the object is lifted above its grasp height
    place_clearance: float = 0.012  # m between the object's bottom and its support at release

    def __post_init__(self) -> None:
        from sim.teleop.ik import ArmIK

        self.spec = self.workcell.spec
        self.ik = ArmIK.for_robot(self.workcell.robot)
        self.dt = 1.0 / self.workcell.control_hz
        self._phase: _Phase | None = None
        self._grasp: Grasp | None = None
        self._T_ee_obj: np.ndarray | None = None

    # ------------------------------------------------------------------ public
    @property
    def phase(self) -> str:
        """Name of the current phase (`PHASES`)."""
        return "rise" if self._phase is None else self._phase.name

    @property
    def done(self) -> bool:
        """Whether the sequence has finished (the controller then holds still)."""
        return self.phase == "done"

    def act(self, obs: Observation) -> np.ndarray:
        """The action for this control step."""
        if self._phase is None:
            self._start(obs)
        phase = self._phase
        assert phase is not None
        if phase.elapsed >= phase.steps + (self.timing.settle if phase.name != "done" else 0):
            self._advance(obs)
            phase = self._phase
            assert phase is not None
        f = smoothstep(phase.elapsed / max(phase.steps, 1))
        target = interpolate_pose(phase.start, phase.end, f)
        hand = phase.hand_start + (phase.hand_end - phase.hand_start) * min(
            1.0, phase.elapsed / max(phase.steps, 1)
        )
        phase.elapsed += 1
        arm = self.ik.step(obs.arm_q, target, self.dt)
        return np.concatenate([arm, hand])

    # ------------------------------------------------------------------ phases
    def _object_pose(self, obs: Observation) -> np.ndarray:
        return pose7_to_matrix(obs.objects[obs.target_object])

    def _compute_grasp(self, obs: Observation) -> Grasp:
        spec = self.workcell.env.target_spec
        T_obj = self._object_pose(obs)
        if self.spec.gripper_kind == "ability":
            return ability_grasp(spec, T_obj, self.ability_params, self.ability_top_params)
        return parallel_grasp(spec, T_obj)

    def _start(self, obs: Observation) -> None:
        self._grasp = self._compute_grasp(obs)
        ee = pose7_to_matrix(obs.ee_pose)
        g = self._grasp.ee_pose
        safe = make_pose(g[:3, :3], np.r_[ee[:3, 3][:2], max(self.safe_height, ee[2, 3])])
        hand_now = np.asarray(obs.hand_q, dtype=np.float64)
        self._phase = _Phase("rise", ee, safe, hand_now, self._grasp.preshape, self.timing.rise)

    def _advance(self, obs: Observation) -> None:
        prev = self._phase
        grasp = self._grasp
        assert prev is not None and grasp is not None
        t = self.timing
        name = PHASES[PHASES.index(prev.name) + 1] if prev.name != "done" else "done"
        g = grasp.ee_pose
        here = prev.end
        hand = prev.hand_end
        if name == "above":
            above = grasp.pregrasp.copy()
            above[2, 3] += grasp.approach_height
            nxt = _Phase(name, here, above, hand, grasp.preshape, t.above)
        elif name == "descend":
            nxt = _Phase(name, here, grasp.pregrasp, hand, grasp.preshape, t.descend)
        elif name == "approach":
            nxt = _Phase(name, here, g, hand, grasp.preshape, t.approach)
        elif name == "close":
            nxt = _Phase(name, here, here, hand, grasp.closed, t.close)
        elif name == "lift":
            up = here.copy()
            up[2, 3] += self.lift_height
            nxt = _Phase(name, here, up, hand, grasp.closed, t.lift)
        elif name == "carry":
            # Where the hand must be for the object (as it sits in the hand now) to be above
            # the goal: keeps working when the grasp slipped a little.
            ee_now = pose7_to_matrix(obs.ee_pose)
            self._T_ee_obj = np.linalg.inv(ee_now) @ self._object_pose(obs)
            place = self._place_ee_pose(obs, here)
            above = place.copy()
            above[2, 3] = max(above[2, 3] + 0.1, here[2, 3])
            nxt = _Phase(name, here, above, hand, grasp.closed, t.carry)
        elif name == "lower":
            nxt = _Phase(name, here, self._place_ee_pose(obs, here), hand, grasp.closed, t.lower)
        elif name == "release":
            nxt = _Phase(name, here, here, hand, grasp.open, t.release)
        elif name == "retreat":
            up = here.copy()
            up[2, 3] += 0.1
            nxt = _Phase(name, here, up, hand, grasp.open, t.retreat)
        else:
            nxt = _Phase("done", here, here, hand, hand, 1)
        self._phase = nxt

    def _place_ee_pose(self, obs: Observation, ee_now: np.ndarray) -> np.ndarray:
        if obs.goal_pose is None or self._T_ee_obj is None:
            raise SimError(f"task {self.workcell.task} has no goal pose to place at")
        obj_now = ee_now @ self._T_ee_obj
        # Stand the object upright (a grasp often tilts it; stack and insertion need it
        # upright) with the least rotation, keeping its yaw, and put its centre over the goal.
        z_axis = obj_now[:3, 2]
        axis = np.cross(z_axis, [0.0, 0.0, 1.0])
        angle = float(np.arctan2(np.linalg.norm(axis), z_axis[2]))
        upright = np.eye(3)
        if np.linalg.norm(axis) > 1e-9:
            upright = Rotation.from_rotvec(axis / np.linalg.norm(axis) * angle).as_matrix()
        goal = obs.goal_pose[:3] + np.array([0.0, 0.0, self.place_clearance])
        obj_goal = make_pose(upright @ obj_now[:3, :3], goal)
        return obj_goal @ np.linalg.inv(self._T_ee_obj)


@dataclass(frozen=True)
class EpisodeResult:
    """Outcome of running a scripted episode."""

    success: bool
    failure: str | None
    steps: int


def run_scripted_episode(
    workcell: Workcell,
    seed: int,
    options: dict | None = None,
    *,
    max_steps: int = 400,
    controller: ScriptedController | None = None,
) -> EpisodeResult:
    """Reset `workcell` with `seed` and run the scripted controller until success or failure."""
    obs = workcell.reset(seed, options)
    ctrl = controller or ScriptedController(workcell)
    ctrl._phase = None
    for step in range(1, max_steps + 1):
        obs = workcell.step(ctrl.act(obs))
        if obs.success or obs.failure is not None:
            return EpisodeResult(obs.success, obs.failure, step)
    return EpisodeResult(False, obs.failure, max_steps)
