"""Differential inverse kinematics of the arm: Pink on Pinocchio, eq. (1) of Neural Teleop.

Each control step solves the quadratic program

    min_v  || J(q) v + alpha e(q) ||_W^2  +  lambda || v ||^2
    s.t.   q_min <= q + v dt <= q_max,   |v| <= v_max

where `e` is the end-effector pose error (a body twist, Pink's `FrameTask`), `W` the diagonal of
position/orientation costs, `alpha` the tracking gain and `lambda` the damping. As in Pink, the
decision variable is the displacement ``dq = v dt``, so `lambda` weighs ``||dq||^2``. The QP is
solved by daqp. The next configuration is ``q + v dt``: a position target for the arm's joint
position controller.

One addition to eq. (1), on by default and removable (``posture_cost=0``): a weak posture task that
pulls the redundant 7th degree of freedom towards the robot's rest pose. Without it the elbow
drifts along the null space during a long session until a joint sits on its limit and tracking
degrades; with the default weight its effect on the end-effector error is well below a millimetre.

The model is the robot's mani-skill URDF reduced to its arm joints (hand/gripper locked): the
end-effector frames we use (palm `base`, `panda_hand_tcp`) sit upstream of every hand joint, so
the locked value does not matter. Poses are in the robot base frame (the URDF root link).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pink
import pinocchio as pin
from pink.exceptions import NoSolutionFound
from pink.limits import ConfigurationLimit, VelocityLimit
from pink.tasks import FrameTask, PostureTask

from sim.robots.specs import RobotSpec, get_robot_spec
from sim.teleop.errors import IKSolveError, InvalidJointsError, TeleopError
from sim.teleop.transforms import as_pose

# Simulated joints can report a position a hair beyond their limit (PhysX enforces limits softly).
# We clip that much silently; more than this means the caller passed the wrong vector.
JOINT_LIMIT_SLACK_RAD = 0.05


@dataclass(frozen=True)
class IKConfig:
    """Weights and limits of the differential-IK problem (names follow eq. (1))."""

    tracking_gain: float = 1.0
    """alpha in (0, 1]: fraction of the pose error corrected per step (1 = dead-beat; lower
    values low-pass filter the target at the price of lag)."""
    damping: float = 1e-3
    """lambda >= 0: Tikhonov weight on the step; matters only near singularities."""
    position_cost: float = 1.0
    """Cost per metre of end-effector position error."""
    orientation_cost: float = 1.0
    """Cost per radian of end-effector orientation error."""
    posture_cost: float = 1e-2
    """Cost per radian of distance to the rest pose (null-space regulariser; 0 = pure eq. (1))."""
    velocity_scale: float = 1.0
    """Fraction of the URDF joint velocity limits the solution may use, in (0, 1]."""
    limit_gain: float = 0.5
    """Pink's configuration-limit gain: the share of the remaining distance to a joint limit that
    one step may cover, so joints slow down before reaching their limits."""
    solver: str = "daqp"

    def __post_init__(self) -> None:
        if not 0.0 < self.tracking_gain <= 1.0:
            raise TeleopError(f"tracking_gain must be in (0, 1], got {self.tracking_gain}")
        if not 0.0 < self.velocity_scale <= 1.0:
            raise TeleopError(f"velocity_scale must be in (0, 1], got {self.velocity_scale}")
        if not 0.0 < self.limit_gain <= 1.0:
            raise TeleopError(f"limit_gain must be in (0, 1], got {self.limit_gain}")
        for name in ("damping", "position_cost", "orientation_cost", "posture_cost"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0.0):
                raise TeleopError(f"{name} must be a finite number >= 0, got {value}")


class ArmIK:
    """Differential IK for one robot arm; `step` maps (joints, EE target) to the next joints."""

    def __init__(self, spec: RobotSpec, config: IKConfig | None = None) -> None:
        self.spec = spec
        self.config = config or IKConfig()
        self.joint_names: tuple[str, ...] = spec.arm_joint_names
        self.ee_link: str = spec.ee_link
        self.model = _reduced_arm_model(spec)
        self.dof: int = self.model.nq
        self.lower = self.model.lowerPositionLimit.copy()
        self.upper = self.model.upperPositionLimit.copy()
        self.velocity_limit = (np.asarray(spec.arm_velocity_limit, float)
                               * self.config.velocity_scale)
        self._ee_frame_id = self.model.getFrameId(spec.ee_link)
        self._fk_data = self.model.createData()

        rest = np.clip(np.asarray(spec.rest_arm_q, dtype=np.float64), self.lower, self.upper)
        self._configuration = pink.Configuration(self.model, self.model.createData(), rest)
        self._frame_task = FrameTask(
            spec.ee_link,
            position_cost=float(self.config.position_cost),
            orientation_cost=float(self.config.orientation_cost),
            gain=self.config.tracking_gain,
        )
        self._tasks: list[pink.tasks.Task] = [self._frame_task]
        if self.config.posture_cost > 0.0:
            posture = PostureTask(cost=float(self.config.posture_cost))
            posture.set_target(rest)
            self._tasks.append(posture)
        self._limits = [
            ConfigurationLimit(self.model, config_limit_gain=self.config.limit_gain),
            VelocityLimit(self.model, self.velocity_limit),
        ]

    @classmethod
    def for_robot(cls, robot: str, config: IKConfig | None = None) -> ArmIK:
        """IK for Tandem robot `robot` (a name of `sim.robots.specs.ROBOT_NAMES`)."""
        return cls(get_robot_spec(robot), config)

    def step(self, q: np.ndarray, target: np.ndarray, dt: float) -> np.ndarray:
        """Next arm joint positions, one step of `dt` seconds towards EE pose `target`.

        `q`: (dof,) current arm joints in `joint_names` order; `target`: 4x4 ``T_base_ee`` in the
        robot base frame. The result respects joint position limits and ``|q_next - q| <=
        velocity_limit * dt``.

        Driving a position-controlled arm, pass the previous *command* as `q`, not the measured
        joints: the measurement lags the command, and stepping from it would throttle the arm
        below its velocity limit. Re-sync to the measured joints when the two drift apart (the
        arm blocked by contact), or the command winds up and jumps once the arm is free.
        """
        q = self._checked_joints(q)
        target_pose = as_pose(target, "IK target")
        if not (np.isfinite(dt) and dt > 0.0):
            raise TeleopError(f"dt must be a positive number of seconds, got {dt}")
        self._configuration.update(q)
        self._frame_task.set_target(pin.SE3(target_pose[:3, :3], target_pose[:3, 3]))
        try:
            velocity = pink.solve_ik(
                self._configuration,
                self._tasks,
                dt,
                solver=self.config.solver,
                damping=self.config.damping,
                limits=self._limits,
            )
        except NoSolutionFound as exc:
            raise IKSolveError(f"differential IK found no solution: {exc}") from exc
        # The QP meets its bounds only to solver tolerance; clip so the guarantees are exact.
        max_step = self.velocity_limit * dt
        step = np.clip(velocity * dt, -max_step, max_step)
        return np.clip(q + step, self.lower, self.upper)

    def forward(self, q: np.ndarray) -> np.ndarray:
        """4x4 ``T_base_ee`` of arm joints `q` (forward kinematics)."""
        q = self._checked_joints(q, clip=False)
        pin.framesForwardKinematics(self.model, self._fk_data, q)
        return self._fk_data.oMf[self._ee_frame_id].homogeneous.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """(6, dof) EE Jacobian: rows [linear velocity of the EE origin; angular velocity], both
        in base-frame axes, so ``d(p_ee)/dq = J[:3]`` (Pinocchio's LOCAL_WORLD_ALIGNED)."""
        q = self._checked_joints(q, clip=False)
        return pin.computeFrameJacobian(
            self.model, self._fk_data, q, self._ee_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).copy()

    def _checked_joints(self, q: np.ndarray, clip: bool = True) -> np.ndarray:
        joints = np.asarray(q, dtype=np.float64)
        if joints.shape != (self.dof,):
            raise InvalidJointsError(
                f"{self.spec.name} arm has {self.dof} joints {self.joint_names}, got shape "
                f"{np.shape(q)}"
            )
        if not np.all(np.isfinite(joints)):
            raise InvalidJointsError(f"arm joints have non-finite entries: {joints}")
        if not clip:
            return joints
        violation = np.maximum(self.lower - joints, joints - self.upper)
        if violation.max() > JOINT_LIMIT_SLACK_RAD:
            worst = int(np.argmax(violation))
            raise InvalidJointsError(
                f"{self.joint_names[worst]} = {joints[worst]:.3f} is outside its limits "
                f"[{self.lower[worst]:.3f}, {self.upper[worst]:.3f}] by more than "
                f"{JOINT_LIMIT_SLACK_RAD} rad"
            )
        return np.clip(joints, self.lower, self.upper)


def _reduced_arm_model(spec: RobotSpec) -> pin.Model:
    full = pin.buildModelFromUrdf(spec.urdf_path)
    missing = [name for name in spec.arm_joint_names if not full.existJointName(name)]
    if missing:
        raise TeleopError(f"{spec.urdf_path} lacks arm joints {missing}")
    if not full.existFrame(spec.ee_link):
        raise TeleopError(f"{spec.urdf_path} has no frame {spec.ee_link!r}")
    to_lock = [
        full.getJointId(name)
        for name in full.names[1:]
        if name not in spec.arm_joint_names
    ]
    model = pin.buildReducedModel(full, to_lock, pin.neutral(full))
    reduced_names = tuple(model.names[1:])
    if reduced_names != spec.arm_joint_names:
        # Pinocchio orders joints by the kinematic tree; our vectors follow the spec's order.
        raise TeleopError(
            f"URDF arm joint order {reduced_names} differs from the spec's {spec.arm_joint_names}"
        )
    return model
