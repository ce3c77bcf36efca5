"""`GraspExecutor`: carry out a grasp in a `Workcell` — approach, close, lift — and judge it.

Phases (at the robot's control rate, the arm driven through `ArmIK` one step at a time, exactly
as teleoperation drives it):

1. transit: the palm moves to a point `transit_clearance` above the pre-grasp and comes down
   onto it, while the hand takes its pre-shape; each leg is timed by its length and by its
   turn (`transit_speed`, `transit_turn_speed`), so the arm can follow a large wrist turn;
2. approach: straight along the palm normal from the pre-grasp into the grasp pose;
3. close: fingers and thumb flexion ramp to the grasp's closure and are held;
4. lift: the palm rises `lift_height`; then the hand holds still for a moment.

The grasp runs closed-loop (`policies.grasp.stepper.GraspRun`, which `execute` and the session's
stepped grasp both drive) at the end of each phase in `arrival_phases` (by default only the
transit, the pre-grasp): it keeps commanding that pose until the measured palm is within
`arrival_position` / `arrival_rotation` of it, or `max_arrival_steps` ticks have passed.
Measured on held-out objects the rate-limited IK arrives at the pre-grasp 0.1 m late after an
open-loop transit from the rest pose: the approach then came in sideways and the fingers closed
while the palm was still moving.

The pre-shape follows what works for the Ability hand in this simulator (see
`sim.scripted.grasps`): the thumb is already rotated into opposition, standing out of the palm
like a post, and the fingers are slightly curled. Closing then only flexes: the fingers wrap the
object's far side and press it against the thumb. Closing thumb and fingers together from a flat
hand sweeps light objects away before the thumb arrives.

Success means the object ended at least `success_height` above where it started and is still in
the hand (near the palm), not thrown or dragged along the table.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from policies.errors import PolicyInputError
from policies.geometry import interpolate_pose, pose7_to_matrix, rotation_angle
from policies.grasp.hand_pose import HandPose
from policies.grasp.stepper import GraspRun
from sim.teleop.ik import ArmIK

if TYPE_CHECKING:
    from sim.robots.specs import RobotSpec
    from sim.workcell import Observation, Workcell

THUMB_ROTATION = "thumb_q1"  # the Ability thumb's opposition joint
THUMB_FLEXION = "thumb_q2"


@dataclass(frozen=True)
class ExecutorConfig:
    """Speeds and thresholds of the grasp motion."""

    standoff: float = 0.08  # m between pre-grasp and grasp along the palm normal
    transit_speed: float = 0.35  # m/s of the palm towards the pre-grasp
    # rad/s of the palm's rotation during the transit. A leg timed by its length alone turned
    # the palm up to ~5 rad/s from a side-on operator pose to a palm-down pre-grasp; the
    # differential IK could not follow, the arm swung the palm 30-40 cm off the path and down
    # onto the object (5 of 16 shared failures on held-out seeds 4-7, none at 1.5 rad/s).
    transit_turn_speed: float = 1.5
    transit_min_steps: int = 8
    transit_clearance: float = 0.1  # m above the pre-grasp the transit passes through
    direct_transit_distance: float = 0.05  # m: closer than this, go straight to the pre-grasp
    rise_first_below: float = 0.03  # m under the transit's via point: rise vertically first
    # Segment lengths. A session's hand-over was ~6 s of which ~2.6 s were these fixed ticks at
    # their earlier values (settle 4, pre-grasp settle 16, approach 16, close 22, lift 22, hold
    # 4); the shorter ones lifted as often on held-out objects (Table II, cvae, seeds 0-3:
    # autonomous 136/140 both, shared 135/139 against 128/139; fresh seeds 12-15: 132/140
    # against 133/140 and 130/140 both). Shorter still (settle 1, approach 8, close 8, lift 10)
    # began to drop objects (132/140, 129/139 on seeds 0-3). The transit's closed-loop arrival
    # is what waits for the arm; the pre-grasp settle only lets it come to rest. Grasp
    # synthesis still lift-tests under the earlier values (`policies.grasp.synthesis.
    # LIFT_TEST_PLAN`): labels from the shorter plan trained worse checkpoints.
    settle_steps: int = 2  # ticks at the end of every segment for the arm to arrive
    pregrasp_settle_steps: int = 4  # extra ticks at the pre-grasp after a transit
    finger_preshape: float = 0.3  # rad of finger flexion while approaching
    approach_steps: int = 10
    close_steps: int = 12
    squeeze_steps: int = 0  # extra ticks holding the closed hand before the lift
    # Closed-loop arrival (`GraspRun`): hold a phase's end pose until the palm is there.
    arrival_position: float = 0.004  # m
    arrival_rotation: float = np.radians(3.0)  # rad
    max_arrival_steps: int = 40
    # Only the transit waits for the palm. At the end of the approach the palm often stalls
    # against the object 5-13 mm short of the grasp pose (8 of 14 held-out trials), so a hold
    # there waited its full 40 ticks (2 s of a session's hand-over) without moving; without it
    # 20/21 autonomous and 21/21 shared held-out trials lifted, as with it.
    arrival_phases: tuple[str, ...] = ("transit",)
    ik_from_measured: bool = True  # IK seeded from measured joints (else the last command)
    # Share of the close over which each joint group moves (start, end), see `closing`.
    finger_window: tuple[float, float] = (0.0, 1.0)
    thumb_rotation_window: tuple[float, float] = (0.0, 0.3)  # already there after the pre-shape
    thumb_flexion_window: tuple[float, float] = (0.3, 1.0)
    lift_height: float = 0.12  # m
    lift_steps: int = 12
    hold_steps: int = 2  # extra ticks holding the object up before judging
    success_height: float = 0.05  # m the object must rise
    in_hand_distance: float = 0.15  # m from the palm origin to the object, after lifting


@dataclass(frozen=True)
class GraspTarget:
    """What the arm and hand should aim at on one control tick of a grasp."""

    phase: str  # transit | approach | close | lift
    palm: np.ndarray  # 4x4 palm target in the robot base frame
    hand: np.ndarray  # hand joint targets (action order)


@dataclass(frozen=True)
class GraspOutcome:
    """What happened when a grasp was executed."""

    success: bool
    reason: str  # "lifted", "not_lifted", "dropped", "sim_error:<...>"
    object_rise: float  # m the object rose
    steps: int
    phase_steps: dict[str, int] = field(default_factory=dict)


def _ramp(t: float, start: float, end: float) -> float:
    return min(1.0, max(0.0, (t - start) / (end - start)))


def _smoothstep(t: float) -> float:
    t = min(1.0, max(0.0, t))
    return t * t * (3.0 - 2.0 * t)


@dataclass(frozen=True)
class _NoWorkcell:
    """The workcell of an executor that only plans (`GraspExecutor.for_planning`): planning
    reads the robot spec and nothing else; executing needs a real workcell."""

    spec: RobotSpec

    def observe(self) -> Observation:
        raise PolicyInputError("this GraspExecutor only plans (for_planning): it has no workcell "
                               "to execute a grasp in")

    def step(self, action: np.ndarray) -> Observation:
        return self.observe()


class GraspExecutor:
    """Runs grasps for one robot in one workcell (anything with the `Workcell` interface)."""

    @classmethod
    def for_planning(cls, spec: RobotSpec, ik: ArmIK | None = None,
                     config: ExecutorConfig = ExecutorConfig()) -> GraspExecutor:
        """An executor without a workcell, for `plan`, the hand shaping helpers and a
        `GraspRun` driven by someone else (the session's stepped grasp); `execute` refuses."""
        return cls(_NoWorkcell(spec), ik, config)  # type: ignore[arg-type]

    def __init__(self, workcell: Workcell, ik: ArmIK | None = None,
                 config: ExecutorConfig = ExecutorConfig()) -> None:
        self.workcell = workcell
        self.spec = workcell.spec
        self.ik = ik if ik is not None else ArmIK(self.spec)
        self.config = config
        self.dt = self.spec.control_dt
        names = self.spec.hand_joint_names
        self._thumb = [names.index(n) for n in (THUMB_ROTATION, THUMB_FLEXION) if n in names]

    def preshape(self, fingers: np.ndarray) -> np.ndarray:
        """The hand posture during transit and approach for a grasp closing to `fingers`: the
        thumb rotated as at the grasp but not flexed, the fingers curled `finger_preshape`."""
        out = np.asarray(self.spec.rest_hand_q, dtype=np.float64).copy()
        if self.spec.gripper_kind != "ability":
            return out
        names = self.spec.hand_joint_names
        for name in ("index_q1", "middle_q1", "ring_q1", "pinky_q1"):
            out[names.index(name)] = self.config.finger_preshape
        out[names.index(THUMB_ROTATION)] = fingers[names.index(THUMB_ROTATION)]
        return out

    def thumb_q(self, fingers: np.ndarray) -> np.ndarray:
        """(rotation, flexion) of the thumb in a finger-target vector (zeros without a thumb)."""
        if len(self._thumb) != 2:
            return np.zeros(2)
        return np.asarray(fingers, dtype=np.float64)[self._thumb]

    def closing(self, start: np.ndarray, fingers: np.ndarray, t: float) -> np.ndarray:
        """Hand targets a fraction `t` of the way through closing from `start` to `fingers`:
        each joint group moves over its own window of the close (`ExecutorConfig`); the thumb
        flexes after the fingers have started to wrap the object."""
        names = self.spec.hand_joint_names
        cfg = self.config
        share = np.full(len(fingers), _ramp(t, *cfg.finger_window))
        if self.spec.gripper_kind == "ability":
            share[names.index(THUMB_ROTATION)] = _ramp(t, *cfg.thumb_rotation_window)
            share[names.index(THUMB_FLEXION)] = _ramp(t, *cfg.thumb_flexion_window)
        return start + share * (np.asarray(fingers) - start)

    def _transit_legs(
        self, start: np.ndarray, pregrasp: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        """Straight to the pre-grasp when close; otherwise via a point `transit_clearance`
        above it, so the hand comes down onto the pre-grasp instead of sweeping through the
        object on its way. A hand that starts below that point (an operator's pre-grasp beside
        the object) first rises straight up, unchanged: moving across and re-shaping the hand
        (the thumb swinging into opposition) at the object's height knocked objects over in
        shared-mode trials. Each leg: (from, to, hand blend at start, hand blend at end)."""
        cfg = self.config
        if np.linalg.norm(pregrasp[:3, 3] - start[:3, 3]) < cfg.direct_transit_distance:
            return [(start, pregrasp, 0.0, 1.0)]
        above = pregrasp.copy()
        above[2, 3] = max(above[2, 3] + cfg.transit_clearance, start[2, 3])
        legs = [(start, above, 0.0, 1.0), (above, pregrasp, 1.0, 1.0)]
        if start[2, 3] < above[2, 3] - cfg.rise_first_below:
            risen = start.copy()
            risen[2, 3] = above[2, 3]
            legs = [(start, risen, 0.0, 0.0), (risen, above, 0.0, 1.0), (above, pregrasp, 1.0, 1.0)]
        return legs

    def _transit_steps(self, a: np.ndarray, b: np.ndarray) -> int:
        """Ticks of the transit leg from pose `a` to `b`: long enough for both its length at
        `transit_speed` and its turn at `transit_turn_speed`, and at least `transit_min_steps`."""
        cfg = self.config
        ticks = max(np.linalg.norm(b[:3, 3] - a[:3, 3]) / (cfg.transit_speed * self.dt),
                    rotation_angle(a[:3, :3], b[:3, :3]) / (cfg.transit_turn_speed * self.dt))
        return max(cfg.transit_min_steps, int(np.ceil(ticks)))

    def plan(
        self, grasp: HandPose, start_pose: np.ndarray, start_hand: np.ndarray,
        from_pregrasp: bool = False,
    ) -> Iterator[GraspTarget]:
        """The grasp as one (palm target, hand target) per control tick, from the palm pose
        `start_pose` (4x4) and hand joints `start_hand`, open loop: `GraspRun` drives it and adds
        the arrival holds (`execute` and the session's stepped grasp both go through it).

        Every segment eases in and out (smoothstep), and ends with `settle_steps` ticks at its
        end point so the arm arrives before the next segment starts."""
        cfg = self.config
        pregrasp = grasp.pregrasp(cfg.standoff)
        hand_open = self.preshape(grasp.fingers)

        def segment(phase: str, a: np.ndarray, b: np.ndarray, n: int,
                    hand_of) -> Iterator[GraspTarget]:
            for i in range(1, n + 1):
                t = _smoothstep(i / n)
                yield GraspTarget(phase, interpolate_pose(a, b, t), hand_of(t))
            for _ in range(cfg.settle_steps):
                yield GraspTarget(phase, b, hand_of(1.0))

        if not from_pregrasp:
            # The measured joints may sit a hair beyond a limit (the solver's contact
            # resolution: -1e-4 rad seen on thumb_q2), which a blend from them would command,
            # and the task policy's validity check refuses (a lost episode in an evaluation).
            hand_now = np.clip(np.asarray(start_hand, dtype=np.float64),
                               self.spec.hand_lower, self.spec.hand_upper)
            for a, b, t0, t1 in self._transit_legs(start_pose, pregrasp):
                n = self._transit_steps(a, b)
                yield from segment("transit", a, b, n, lambda t, t0=t0, t1=t1: (
                    (1 - (t0 + (t1 - t0) * t)) * hand_now + (t0 + (t1 - t0) * t) * hand_open
                ))
            # At the pre-grasp the arm is still catching up (position lag, the redundant joint
            # drifting towards its posture target); approaching before it has settled sweeps
            # the hand sideways into the object.
            for _ in range(cfg.pregrasp_settle_steps):
                yield GraspTarget("transit", pregrasp, hand_open)
        yield from segment("approach", pregrasp, grasp.wrist, cfg.approach_steps,
                           lambda t: hand_open)
        yield from segment("close", grasp.wrist, grasp.wrist, cfg.close_steps,
                           lambda t: self.closing(hand_open, grasp.fingers, t))
        for _ in range(cfg.squeeze_steps):
            yield GraspTarget("close", grasp.wrist, grasp.fingers)
        lifted = grasp.wrist.copy()
        lifted[2, 3] += cfg.lift_height
        yield from segment("lift", grasp.wrist, lifted, cfg.lift_steps, lambda t: grasp.fingers)
        for _ in range(cfg.hold_steps):
            yield GraspTarget("lift", lifted, grasp.fingers)

    def judge(self, obs: Observation, target_object: str, start_z: float, steps: int = 0,
              phase_steps: dict[str, int] | None = None) -> GraspOutcome:
        """Whether the object in `obs` was lifted: risen `success_height` above `start_z` and
        within `in_hand_distance` of the palm."""
        cfg = self.config
        obj = obs.objects[target_object]
        rise = float(obj[2] - start_z)
        palm = pose7_to_matrix(obs.ee_pose)[:3, 3]
        in_hand = float(np.linalg.norm(obj[:3] - palm)) < cfg.in_hand_distance
        phases = dict(phase_steps or {})
        if rise >= cfg.success_height and in_hand:
            return GraspOutcome(True, "lifted", rise, steps, phases)
        return GraspOutcome(False, "dropped" if rise > 0.01 else "not_lifted", rise, steps, phases)

    def execute(
        self, grasp: HandPose, target_object: str | None = None, from_pregrasp: bool = False
    ) -> GraspOutcome:
        """Approach, close and lift; the workcell is left in its final state. The grasp runs as
        a `GraspRun` (the plan with closed-loop arrival), exactly as a session steps it.

        `from_pregrasp`: the arm already stands at the pre-grasp (grasp synthesis places it
        there), so the transit phase is skipped.
        """
        from sim.errors import SimError

        obs = self.workcell.observe()
        run = GraspRun(self, grasp, obs, target_object or obs.target_object,
                       from_pregrasp=from_pregrasp)
        try:
            while (action := run.action(obs)) is not None:
                obs = self.workcell.step(action)
        except SimError as exc:  # a solver or physics failure is a failed grasp, not a crash
            return GraspOutcome(False, f"sim_error:{type(exc).__name__}", 0.0, run.steps,
                                dict(run.phase_steps))
        return run.judge(obs)

    def arrived(self, obs: Observation, palm: np.ndarray) -> bool:
        """Whether the measured palm in `obs` is within the arrival tolerances of 4x4 `palm`."""
        measured = pose7_to_matrix(obs.ee_pose)
        return bool(
            np.linalg.norm(measured[:3, 3] - palm[:3, 3]) < self.config.arrival_position
            and rotation_angle(measured[:3, :3], palm[:3, :3]) < self.config.arrival_rotation
        )
