"""Clutch-relative arm mapping: a tracked controller/wrist pose -> an end-effector target.

DexGrasp Copilot's mapping is ``T_e,t = T_e,0 · (T_c,0^-1 · T_c,t)``: while the clutch is held,
the EE repeats the controller's motion since the clutch was engaged (``T_c,0``, ``T_e,0``
captured at engage). Releasing freezes the target; engaging again restarts from the EE's pose
then ("indexing", like lifting a mouse off the table), so the operator can cover a large
workspace from a comfortable posture.

Convention (the part the formula leaves open). Read literally, ``T_c,0^-1 · T_c,t`` is the motion
in the *controller's own* frame and right-multiplying ``T_e,0`` replays it in the *EE's own*
frame. That is only what an operator expects when the controller and the EE happen to be
oriented alike at engage time (Neural Teleop waits for exactly that). In general they are not —
a palm-down hand versus a controller held pointing forward — and a literal replay would turn a
push "forward" into a motion along whatever the EE's x axis is, and a yaw of the wrist into a
roll of the tool. Operators steer by what they see, in the world. So we apply both parts of the
motion in the robot base frame, after aligning the operator's frame to it:

    p_e,t = clamp(p_e,0 + s · R_a (p_c,t - p_c,0))
    R_e,t = R_a (R_c,t R_c,0^T) R_a^T · R_e,0

(`R_a` operator->robot alignment, `s` translation scale). Translation follows the hand's world
displacement; rotation is the hand's world-frame rotation increment, applied about the EE origin
(the tool turns in place; it does not swing around the robot base). This *is* the seed's formula
applied to a virtual controller frame that is aligned with the robot, scaled, and re-oriented at
engage to coincide with the EE — the tests check that equivalence.

The workspace clamp is a pure clamp of the target position (no anchor drift): pushing the
controller past a wall holds the EE at the wall, and the EE leaves the wall only when the
controller comes back to where it crossed it, so the hand-to-robot correspondence is kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from sim.teleop.errors import ClutchNotEngagedError, InvalidPoseError, TeleopError
from sim.teleop.transforms import as_pose, as_rotation, make_pose

# OpenXR (and WebXR) reference spaces are right-handed, y up, -z forward, x right. Robot base
# frames (ManiSkill, URDF) are x forward, y left, z up. With the operator facing the robot's
# forward direction (standing behind it, the view a first-person teleop setup gives):
#   robot x (forward) = -z_xr,  robot y (left) = -x_xr,  robot z (up) = y_xr.
# Rows are robot axes written in the OpenXR frame, so v_robot = OPENXR_TO_ROBOT @ v_xr.
OPENXR_TO_ROBOT: np.ndarray = np.array(
    [[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
)


def operator_alignment(
    operator_yaw_deg: float = 0.0, device_to_z_up: np.ndarray | None = None
) -> np.ndarray:
    """Operator->robot rotation for an operator whose forward is `operator_yaw_deg` from the
    robot's +x, counter-clockwise seen from above (180 = operator facing the robot across the
    table, motions mirrored). `device_to_z_up` maps the device frame to a z-up frame with x
    forward; the default is OpenXR's (`OPENXR_TO_ROBOT`)."""
    base = (OPENXR_TO_ROBOT if device_to_z_up is None
            else as_rotation(device_to_z_up, "device_to_z_up"))
    yaw = np.deg2rad(operator_yaw_deg)
    rotation_z = np.array(
        [[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]]
    )
    return rotation_z @ base


@dataclass(frozen=True)
class WorkspaceBox:
    """Axis-aligned box in the robot base frame (metres) that EE targets are clamped into."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def __post_init__(self) -> None:
        lower, upper = np.asarray(self.lower, float), np.asarray(self.upper, float)
        if lower.shape != (3,) or upper.shape != (3,):
            raise TeleopError("workspace bounds must be 3-vectors")
        finite = np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
        if not (finite and np.all(lower < upper)):
            raise TeleopError(
                f"workspace needs finite lower < upper, got {self.lower}, {self.upper}")

    def clamp(self, position: np.ndarray) -> np.ndarray:
        """`position` moved to the nearest point of the box."""
        return np.clip(position, self.lower, self.upper)


@dataclass(frozen=True, eq=False)
class ClutchConfig:
    """How operator motion maps to EE motion."""

    alignment: np.ndarray = field(default_factory=lambda: OPENXR_TO_ROBOT.copy())
    """Rotation operator frame -> robot base frame (v_robot = alignment @ v_operator)."""
    translation_scale: float = 1.0
    """EE displacement per metre of controller displacement (< 1 for fine work)."""
    workspace: WorkspaceBox | None = None
    """Box the target position is clamped into; None = no clamp (IK limits still apply)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "alignment", as_rotation(self.alignment, "alignment"))
        if not (np.isfinite(self.translation_scale) and self.translation_scale > 0.0):
            raise TeleopError(f"translation_scale must be > 0, got {self.translation_scale}")


class ClutchMapping:
    """Clutch state machine: `engage` / `release` and the EE `target` for a controller pose."""

    def __init__(self, config: ClutchConfig | None = None) -> None:
        self.config = config or ClutchConfig()
        self._engaged = False
        self._controller_rotation_0 = np.eye(3)  # robot axes
        self._controller_position_0 = np.zeros(3)  # robot axes, unscaled
        self._ee_0: np.ndarray | None = None
        self._last_target: np.ndarray | None = None

    @property
    def engaged(self) -> bool:
        """True while the clutch is held (targets follow the controller)."""
        return self._engaged

    def engage(self, controller_pose: np.ndarray, ee_pose: np.ndarray) -> None:
        """Start following: capture ``T_c,0`` (operator frame) and ``T_e,0`` (robot base frame).

        Pass the EE's *current* pose (forward kinematics of the measured joints) rather than the
        last target, so offsets from a clamped or unreachable target do not carry over.
        """
        controller = as_pose(controller_pose, "controller pose")
        ee = as_pose(ee_pose, "EE pose")
        alignment = self.config.alignment
        self._controller_rotation_0 = alignment @ controller[:3, :3]
        self._controller_position_0 = alignment @ controller[:3, 3]
        self._ee_0 = ee.copy()
        self._last_target = self._clamped(ee)
        self._engaged = True

    def release(self) -> None:
        """Stop following; `target` keeps returning the last target until the next `engage`."""
        self._engaged = False

    def target(self, controller_pose: np.ndarray | None = None) -> np.ndarray:
        """4x4 EE target ``T_base_ee``: follows `controller_pose` while engaged, else frozen."""
        if self._last_target is None or self._ee_0 is None:
            raise ClutchNotEngagedError("the clutch has never been engaged: no EE target yet")
        if not self._engaged:
            return self._last_target.copy()
        if controller_pose is None:
            raise InvalidPoseError("an engaged clutch needs the controller pose")
        controller = as_pose(controller_pose, "controller pose")
        alignment = self.config.alignment
        rotation_t = alignment @ controller[:3, :3]
        position_t = alignment @ controller[:3, 3]
        world_rotation_increment = rotation_t @ self._controller_rotation_0.T
        position = self._ee_0[:3, 3] + self.config.translation_scale * (
            position_t - self._controller_position_0
        )
        target = make_pose(world_rotation_increment @ self._ee_0[:3, :3], position)
        self._last_target = self._clamped(target)
        return self._last_target.copy()

    def _clamped(self, pose: np.ndarray) -> np.ndarray:
        if self.config.workspace is None:
            return pose.copy()
        clamped = pose.copy()
        clamped[:3, 3] = self.config.workspace.clamp(pose[:3, 3])
        return clamped
