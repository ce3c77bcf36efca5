"""The arm's side of a hand-policy trial: approach, wait while the hand grasps, lift, hold, shake.

A hand policy is tested (and its training episodes generated) with the arm scripted and the hand
left to the policy, as in a copilot session where the operator moves the arm and the policy
owns the fingers. The script brings the open hand to a grasp pose of the object: the scripted
grasp (`approach="scripted"`: `sim.scripted.grasps.ability_grasp`, the same approach as
`ScriptedController`) or the top cage grip operators use (`approach="cage"`:
`ability_cage_grasp`, jittered from the seed as one reach of many), then says *grasp now*
(`ArmCommand.grasp`, what the operator's request or the proximity trigger is in a session) and
holds the arm still while the hand closes, lifts the object, holds it still for `hold` steps and
then shakes the arm for `shake` steps: a seeded sum of sinusoids in position and orientation
about the lifted pose, the scripted perturbation of the tactile test.

The script only moves the arm; the hand targets are the caller's, except before the trigger,
where `ArmCommand.preshape` is the posture the open hand approaches with.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from sim.errors import SimError
from sim.objects.spec import ObjectSpec
from sim.scripted.grasps import Grasp, ability_cage_grasp, ability_grasp
from sim.scripted.motion import interpolate_pose, make_pose, pose7_to_matrix, smoothstep
from sim.workcell import Observation, Workcell

TRIAL_PHASES = ("rise", "above", "descend", "approach", "close", "lift", "hold", "shake", "done")
"""In order; the hand policy is triggered as "close" begins."""
GraspSource = Callable[[ObjectSpec, np.ndarray, np.random.Generator], Grasp]
"""Where the arm brings the hand for an object (its spec, its 4x4 pose in the base frame), the
trial's own generator at hand for a jittered reach."""


def _scripted(spec: ObjectSpec, pose: np.ndarray, rng: np.random.Generator) -> Grasp:
    return ability_grasp(spec, pose)


def _cage(spec: ObjectSpec, pose: np.ndarray, rng: np.random.Generator) -> Grasp:
    return ability_cage_grasp(spec, pose, rng=rng)


APPROACHES: dict[str, GraspSource] = {"scripted": _scripted, "cage": _cage}
"""The named approaches: the scripted grasp pose, or the operators' top cage grip (jittered).
A caller may pass its own `GraspSource` instead of a name."""


@dataclass(frozen=True)
class TrialTiming:
    """Control steps per phase (20 Hz: 20 steps = 1 s); approach phases as `Timing`."""

    rise: int = 25
    above: int = 30
    descend: int = 25
    approach: int = 20
    close: int = 30  # the arm stays still while the hand closes
    lift: int = 25
    hold: int = 60  # 3 s: the tactile test's first stage
    shake: int = 200  # 10 s: its second stage
    settle: int = 5  # still steps after each approach segment

    def steps(self, phase: str) -> int:
        """Steps of `phase` (one of `TRIAL_PHASES`; "done" lasts one step, then stays)."""
        return 1 if phase == "done" else int(getattr(self, phase))


@dataclass(frozen=True)
class Shake:
    """The scripted perturbation: per axis, a sinusoid of random phase; amplitudes ramp in over
    `ramp_s` so the shake starts without a jolt. The defaults were set once, before any hand
    policy was tried, and not tuned: 3 cm and 0.25 rad per axis at 1.05-1.95 Hz. Measured at
    the palm (seed 5): 7-12 cm of travel per axis, up to 0.6 m/s and 10 m/s^2, an intense
    shake a loose grip does not survive: on train objects it dropped 7-37 % of the grasps
    that had held still, depending on the hand policy."""

    amplitude_m: float = 0.03  # per axis, position
    amplitude_rad: float = 0.25  # per axis, orientation (rotation vector)
    frequency_hz: float = 1.5
    frequency_spread: float = 0.3  # each axis runs at frequency * (1 +- spread): no single beat
    ramp_s: float = 0.5

    def offset(self, t: float, phases: np.ndarray, rates: np.ndarray) -> np.ndarray:
        """(6,) position (m) and rotation-vector (rad) offset `t` seconds into the shake."""
        ramp = min(1.0, t / self.ramp_s) if self.ramp_s > 0 else 1.0
        waves = np.sin(2 * np.pi * self.frequency_hz * rates * t + phases)
        amplitude = np.r_[np.full(3, self.amplitude_m), np.full(3, self.amplitude_rad)]
        return ramp * amplitude * waves


@dataclass(frozen=True)
class ArmCommand:
    """What the script asks for this step."""

    arm: np.ndarray  # arm joint targets
    phase: str
    grasp: bool  # from the trigger on: the hand policy should be grasping
    preshape: np.ndarray  # hand posture while approaching (before the trigger)


@dataclass
class HandTrialScript:
    """Call `act(obs)` once per control step after `Workcell.reset`."""

    workcell: Workcell
    timing: TrialTiming = field(default_factory=TrialTiming)
    shake: Shake = field(default_factory=Shake)
    seed: int = 0  # draws the shake's phases and rates
    lift_height: float = 0.15  # m
    approach: str | GraspSource = "scripted"  # a name in `APPROACHES`, or a source

    def __post_init__(self) -> None:
        from sim.teleop.ik import ArmIK

        if isinstance(self.approach, str):
            if self.approach not in APPROACHES:
                raise SimError(f"unknown approach {self.approach!r}; one of "
                               f"{', '.join(APPROACHES)}")
            self._source = APPROACHES[self.approach]
        else:
            self._source = self.approach

        self.ik = ArmIK.for_robot(self.workcell.robot)
        self.dt = 1.0 / self.workcell.control_hz
        rng = np.random.default_rng([self.seed, 0x5AC3])
        self._phases = rng.uniform(0.0, 2 * np.pi, 6)
        spread = self.shake.frequency_spread
        self._rates = rng.uniform(1.0 - spread, 1.0 + spread, 6)
        self._grasp: Grasp | None = None
        self._index = 0
        self._elapsed = 0
        self._start = np.eye(4)
        self._end = np.eye(4)

    @property
    def phase(self) -> str:
        """The current phase (`TRIAL_PHASES`)."""
        return TRIAL_PHASES[self._index]

    @property
    def done(self) -> bool:
        """Whether the trial's motion is over."""
        return self.phase == "done"

    @property
    def grasp(self) -> Grasp:
        """The scripted grasp the arm approaches (after the first `act`)."""
        if self._grasp is None:
            raise RuntimeError("act() has not been called yet")
        return self._grasp

    def act(self, obs: Observation) -> ArmCommand:
        """The arm targets for this control step."""
        if self._grasp is None:
            self._begin(obs)
        while not self.done and self._elapsed >= self._limit():
            self._advance()
        target = self._target()
        self._elapsed += 1
        arm = self.ik.step(obs.arm_q, target, self.dt)
        grasp = self._index >= TRIAL_PHASES.index("close")
        return ArmCommand(arm, self.phase, grasp, self.grasp.preshape)

    def _limit(self) -> int:
        # The approach segments end with a few still steps, as ScriptedController's do.
        approaching = self._index < TRIAL_PHASES.index("close")
        return self.timing.steps(self.phase) + (self.timing.settle if approaching else 0)

    def _begin(self, obs: Observation) -> None:
        spec = self.workcell.env.target_spec
        pose = pose7_to_matrix(obs.objects[obs.target_object])
        # Its own stream: the jitter of a seed's reach does not shift its shake.
        self._grasp = self._source(spec, pose, np.random.default_rng([self.seed, 0xCA6E]))
        ee = pose7_to_matrix(obs.ee_pose)
        g = self._grasp.ee_pose
        self._start = ee
        self._end = make_pose(g[:3, :3], np.r_[ee[:3, 3][:2], max(0.25, ee[2, 3])])

    def _advance(self) -> None:
        grasp = self.grasp
        here = self._end
        self._index += 1
        self._elapsed = 0
        self._start = here
        name = self.phase
        if name == "above":
            above = grasp.pregrasp.copy()
            above[2, 3] += grasp.approach_height
            self._end = above
        elif name == "descend":
            self._end = grasp.pregrasp
        elif name == "approach":
            self._end = grasp.ee_pose
        elif name == "lift":
            up = here.copy()
            up[2, 3] += self.lift_height
            self._end = up
        else:  # close, hold, shake, done: stay (the shake moves about this pose)
            self._end = here

    def _target(self) -> np.ndarray:
        steps = max(self.timing.steps(self.phase), 1)
        pose = interpolate_pose(self._start, self._end, smoothstep(self._elapsed / steps))
        if self.phase != "shake":
            return pose
        offset = self.shake.offset(self._elapsed * self.dt, self._phases, self._rates)
        shaken = pose.copy()
        shaken[:3, 3] += offset[:3]
        shaken[:3, :3] = Rotation.from_rotvec(offset[3:]).as_matrix() @ pose[:3, :3]
        return shaken


def object_in_hand(workcell: Workcell, min_height: float = 0.05,
                   max_palm_distance: float = 0.15) -> bool:
    """Whether the target is held: above the table by `min_height` (m, its lowest point may be
    anywhere), near the palm and touched by the robot."""
    env = workcell.env
    obj = env.actor_pose_world(env.target).p
    palm = env.actor_pose_world(env.agent.robot.links_map[workcell.spec.ee_link]).p
    return bool(obj[2] > min_height and np.linalg.norm(obj - palm) < max_palm_distance
                and env.robot_touches(env.target))
