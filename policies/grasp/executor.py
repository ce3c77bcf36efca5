"""`GraspExecutor`: carry out a grasp in a `Workcell` — approach, close, lift — and judge it.

Phases (at the robot's control rate, the arm driven through `ArmIK` one step at a time, exactly
as teleoperation drives it):

1. transit: the palm moves to a point `transit_clearance` above the pre-grasp and comes down
   onto it, while the hand takes its pre-shape;
2. approach: straight along the palm normal from the pre-grasp into the grasp pose;
3. close: fingers and thumb flexion ramp to the grasp's closure and are held;
4. lift: the palm rises `lift_height`; then the hand holds still for a moment.

The pre-shape follows what works for the Ability hand in this simulator (see
`sim.scripted.grasps`): the thumb is already rotated into opposition, standing out of the palm
like a post, and the fingers are slightly curled. Closing then only flexes: the fingers wrap the
object's far side and press it against the thumb. Closing thumb and fingers together from a flat
hand sweeps light objects away before the thumb arrives.

Success means the object ended at least `success_height` above where it started and is still in
the hand (near the palm), not thrown or dragged along the table.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from policies.geometry import pose7_to_matrix
from policies.grasp.hand_pose import HandPose
from sim.teleop.ik import ArmIK

THUMB_ROTATION = "thumb_q1"  # the Ability thumb's opposition joint
THUMB_FLEXION = "thumb_q2"


@dataclass(frozen=True)
class ExecutorConfig:
    """Speeds and thresholds of the grasp motion."""

    standoff: float = 0.08  # m between pre-grasp and grasp along the palm normal
    transit_speed: float = 0.35  # m/s of the palm towards the pre-grasp
    transit_min_steps: int = 8
    transit_clearance: float = 0.1  # m above the pre-grasp the transit passes through
    direct_transit_distance: float = 0.05  # m: closer than this, go straight to the pre-grasp
    settle_steps: int = 6  # extra steps for the arm to catch up with its last target
    finger_preshape: float = 0.3  # rad of finger flexion while approaching
    approach_steps: int = 16
    close_steps: int = 22
    squeeze_steps: int = 3  # the fingers settle on the object before the arm pulls
    contact_lag: float = 0.08  # rad a hand joint trails its target by when it meets the object
    grip_offset: float | None = None  # rad beyond contact the target is held (None: no guard)
    # Share of the close over which each joint group moves (start, end), see `closing`.
    finger_window: tuple[float, float] = (0.0, 1.0)
    thumb_rotation_window: tuple[float, float] = (0.0, 0.3)  # already there after the pre-shape
    thumb_flexion_window: tuple[float, float] = (0.3, 1.0)
    lift_height: float = 0.12  # m
    lift_steps: int = 22
    hold_steps: int = 6
    success_height: float = 0.05  # m the object must rise
    in_hand_distance: float = 0.15  # m from the palm origin to the object, after lifting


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


def _interpolate(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """Pose between 4x4 `a` and `b`: linear position, rotation along the geodesic."""
    from scipy.spatial.transform import Rotation, Slerp

    out = np.eye(4)
    out[:3, 3] = (1 - t) * a[:3, 3] + t * b[:3, 3]
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))
    out[:3, :3] = slerp([t]).as_matrix()[0]
    return out


class GraspExecutor:
    """Runs grasps for one robot in one workcell (anything with the `Workcell` interface)."""

    def __init__(self, workcell, ik: ArmIK | None = None, config: ExecutorConfig = ExecutorConfig()) -> None:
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

    def _guarded(self, nominal: np.ndarray, measured: np.ndarray, held: np.ndarray) -> np.ndarray:
        """Hand targets that stop pressing once a joint meets the object.

        The hand's position drives are stiff; a target far beyond the contact turns into a
        squeeze hundreds of times the object's weight, and a light object squirts out of any
        grasp that is not perfectly balanced. A joint whose measured position trails its target
        by more than `contact_lag` is in contact: its target is frozen `grip_offset` beyond where
        it stopped, which sets the grip force instead of the joint's force limit. `held` (NaN =
        free) is updated in place."""
        cfg = self.config
        if cfg.grip_offset is None:
            return nominal
        direction = np.sign(nominal - np.asarray(self.spec.rest_hand_q))
        lag = (nominal - measured) * direction
        newly = np.isnan(held) & (lag > cfg.contact_lag)
        held[newly] = measured[newly] + direction[newly] * cfg.grip_offset
        out = nominal.copy()
        frozen = ~np.isnan(held)
        out[frozen] = held[frozen]
        return out

    def _transit_legs(
        self, start: np.ndarray, pregrasp: np.ndarray
    ) -> list[tuple[np.ndarray, np.ndarray, float, float]]:
        """Straight to the pre-grasp when close; otherwise via a point `transit_clearance`
        above it, so the hand comes down onto the pre-grasp instead of sweeping through the
        object on its way. Each leg: (from, to, hand blend at start, hand blend at end)."""
        cfg = self.config
        if np.linalg.norm(pregrasp[:3, 3] - start[:3, 3]) < cfg.direct_transit_distance:
            return [(start, pregrasp, 0.0, 1.0)]
        above = pregrasp.copy()
        above[2, 3] = max(above[2, 3] + cfg.transit_clearance, start[2, 3])
        return [(start, above, 0.0, 1.0), (above, pregrasp, 1.0, 1.0)]

    def execute(
        self, grasp: HandPose, target_object: str | None = None, from_pregrasp: bool = False
    ) -> GraspOutcome:
        """Approach, close and lift; the workcell is left in its final state.

        `from_pregrasp`: the arm already stands at the pre-grasp (grasp synthesis places it
        there), so the transit phase is skipped.
        """
        cfg = self.config
        obs = self.workcell.observe()
        name = target_object or obs.target_object
        start_z = float(obs.objects[name][2])
        measured = obs.arm_q.copy()
        hand_open = self.preshape(grasp.fingers)
        phases: dict[str, int] = {}
        steps = 0

        def drive(target: np.ndarray, hand: np.ndarray) -> None:
            nonlocal measured, steps
            # IK from the *measured* joints, as teleoperation does: in contact the arm lags its
            # target, and the next target is then only one bounded step ahead of where the arm
            # is. Integrating the commands instead winds the target up into the object and the
            # stiff position drives push it away or over.
            command = self.ik.step(measured, target, self.dt)
            measured = self.workcell.step(np.concatenate([command, hand])).arm_q

            steps += 1

        try:
            pregrasp = grasp.pregrasp(cfg.standoff)
            start = pose7_to_matrix(obs.ee_pose)
            if not from_pregrasp:
                hand_now = obs.hand_q.copy()
                for a, b, t0, t1 in self._transit_legs(start, pregrasp):
                    n = max(cfg.transit_min_steps, int(np.ceil(
                        np.linalg.norm(b[:3, 3] - a[:3, 3]) / (cfg.transit_speed * self.dt)
                    )))
                    for i in range(1, n + 1):
                        t = t0 + (t1 - t0) * i / n
                        drive(_interpolate(a, b, i / n), (1 - t) * hand_now + t * hand_open)
                for _ in range(cfg.settle_steps):
                    drive(pregrasp, hand_open)
            phases["transit"] = steps
            for i in range(1, cfg.approach_steps + 1):
                drive(_interpolate(pregrasp, grasp.wrist, i / cfg.approach_steps), hand_open)
            phases["approach"] = steps - sum(phases.values())
            held = np.full(len(grasp.fingers), np.nan)  # per joint: target frozen at contact
            hand_cmd = hand_open
            for i in range(1, cfg.close_steps + cfg.squeeze_steps + 1):
                nominal = self.closing(hand_open, grasp.fingers, min(1.0, i / cfg.close_steps))
                hand_cmd = self._guarded(nominal, self.workcell.observe().hand_q, held)
                drive(grasp.wrist, hand_cmd)
            phases["close"] = cfg.close_steps + cfg.squeeze_steps
            lifted = grasp.wrist.copy()
            lifted[2, 3] += cfg.lift_height
            for i in range(1, cfg.lift_steps + 1):
                drive(_interpolate(grasp.wrist, lifted, i / cfg.lift_steps), hand_cmd)
            for _ in range(cfg.hold_steps):
                drive(lifted, hand_cmd)
            phases["lift"] = cfg.lift_steps + cfg.hold_steps
        except Exception as exc:  # a solver or physics failure is a failed grasp, not a crash
            from sim.errors import SimError

            if not isinstance(exc, SimError):
                raise
            return GraspOutcome(False, f"sim_error:{type(exc).__name__}", 0.0, steps, phases)
        final = self.workcell.observe()
        obj = final.objects[name]
        rise = float(obj[2] - start_z)
        palm = pose7_to_matrix(final.ee_pose)[:3, 3]
        in_hand = float(np.linalg.norm(obj[:3] - palm)) < cfg.in_hand_distance
        if rise >= cfg.success_height and in_hand:
            return GraspOutcome(True, "lifted", rise, steps, phases)
        return GraspOutcome(False, "dropped" if rise > 0.01 else "not_lifted", rise, steps, phases)
