"""Can the arm put the palm there? Position IK to convergence, and the table-clearance test.

`ArmIK.step` (sim.teleop) is one rate-limited differential step for streaming teleoperation;
deciding feasibility needs the converged answer, so we iterate damped least squares on the same
Pinocchio model (its `forward`/`jacobian`, a few microseconds each) until the pose error is
within tolerance or the iteration budget is spent.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.geometry import rotation_angle
from policies.grasp.hand_geometry import keypoints_in_base
from sim.teleop.ik import ArmIK


@dataclass(frozen=True)
class ReachConfig:
    """Tolerances and budget of the convergence IK, and the table clearance."""

    position_tolerance: float = 0.004  # m
    rotation_tolerance: float = 0.04  # rad
    max_iterations: int = 80
    damping: float = 0.03  # DLS lambda (in metres/radians of error)
    max_joint_step: float = 0.3  # rad per iteration, keeps the linearisation valid
    table_z: float = 0.0  # table top in the robot base frame (base stands on the table)
    # m every hand keypoint must stay above the table; slightly negative because the keypoints
    # bound the hand from outside and an open fingertip brushing the table is harmless.
    table_clearance: float = -0.012
    # The thumb tip may reach further: its rotator yields when the tip meets the table, and the
    # top cage grasps of low objects (`policies.grasp.synthesis`) stand the thumb on the table
    # beside the object and lift it nonetheless.
    thumb_table_clearance: float = -0.035
    # During the approach the thumb is opposed but not yet flexed: a post standing out of the
    # palm. In the synthesis lift tests, grasps whose post tip would end more than 1.9 cm below the
    # table top at the grasp pose lifted 39 % of the time, against 73-85 % for the next 4 cm: the
    # post meets the table and the palm stops short. `thumb_post_clear` rejects those.
    thumb_post_clearance: float = -0.019


@dataclass(frozen=True)
class IKResult:
    """Outcome of `solve_pose`."""

    q: np.ndarray
    converged: bool
    position_error: float
    rotation_error: float
    iterations: int


def _pose_error(current: np.ndarray, target: np.ndarray) -> np.ndarray:
    # 6-vector [position error; rotation error as a base-frame rotation vector].
    rel = target[:3, :3] @ current[:3, :3].T
    angle = float(np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0)))
    if angle < 1e-9:
        rotvec = np.zeros(3)
    else:
        axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
        s = np.linalg.norm(axis)
        rotvec = axis / s * angle if s > 1e-9 else _rotvec_near_pi(rel)
    return np.concatenate([target[:3, 3] - current[:3, 3], rotvec])


def _rotvec_near_pi(rel: np.ndarray) -> np.ndarray:
    # At 180 degrees the antisymmetric part vanishes; the axis is the dominant column of R + I.
    m = rel + np.eye(3)
    col = m[:, int(np.argmax(np.diag(m)))]
    return col / np.linalg.norm(col) * np.pi


def solve_pose(
    ik: ArmIK, target: np.ndarray, q_seed: np.ndarray, config: ReachConfig = ReachConfig()
) -> IKResult:
    """Arm joints that put the end-effector at 4x4 `target`, from `q_seed`, within limits."""
    q = np.clip(np.asarray(q_seed, dtype=np.float64), ik.lower, ik.upper)
    lam2 = config.damping**2
    pos_err = rot_err = np.inf
    for iteration in range(1, config.max_iterations + 1):
        current = ik.forward(q)
        error = _pose_error(current, target)
        pos_err, rot_err = float(np.linalg.norm(error[:3])), float(np.linalg.norm(error[3:]))
        if pos_err < config.position_tolerance and rot_err < config.rotation_tolerance:
            return IKResult(q, True, pos_err, rot_err, iteration)
        jac = ik.jacobian(q)
        dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), error)
        # A joint resting on a limit and pushed further would stall the iteration after
        # clipping; drop it from this step so the others take over its share of the motion.
        blocked = ((q <= ik.lower + 1e-9) & (dq < 0)) | ((q >= ik.upper - 1e-9) & (dq > 0))
        if blocked.any():
            jac = jac * ~blocked
            dq = jac.T @ np.linalg.solve(jac @ jac.T + lam2 * np.eye(6), error)
        largest = float(np.max(np.abs(dq)))
        if largest > config.max_joint_step:
            dq *= config.max_joint_step / largest
        q = np.clip(q + dq, ik.lower, ik.upper)
    return IKResult(q, False, pos_err, rot_err, config.max_iterations)


def settle_with_arm_ik(
    ik: ArmIK,
    target: np.ndarray,
    q_seed: np.ndarray,
    dt: float,
    config: ReachConfig = ReachConfig(),
    max_steps: int = 120,
) -> IKResult:
    """The joints `ArmIK.step` itself settles on for `target`, stepping from `q_seed`.

    Teleoperation and the grasp executor move the arm with `ArmIK.step` (rate limits, limit
    avoidance, a posture pull towards rest). A configuration from `solve_pose` reaches the same
    pose but may lie on another branch of the redundant arm, or near a joint limit, where the
    executor's next steps twist the wrist. Placing the arm with this keeps it where the executor
    would have brought it."""
    q = np.asarray(q_seed, dtype=np.float64)
    pos_err = rot_err = np.inf
    for step in range(1, max_steps + 1):
        q_next = ik.step(q, target, dt)
        moved = float(np.max(np.abs(q_next - q)))
        q = q_next
        current = ik.forward(q)
        pos_err = float(np.linalg.norm(current[:3, 3] - target[:3, 3]))
        rot_err = float(rotation_angle(current[:3, :3], target[:3, :3]))
        # Done when at the pose *and* the redundant degree of freedom has stopped drifting
        # towards the posture target, or the executor's first steps would still swing the elbow.
        at_pose = pos_err < config.position_tolerance and rot_err < config.rotation_tolerance
        if at_pose and moved < 2e-3:
            return IKResult(q, True, pos_err, rot_err, step)
    converged = pos_err < config.position_tolerance and rot_err < config.rotation_tolerance
    return IKResult(q, converged, pos_err, rot_err, max_steps)


def table_clear(
    wrists: np.ndarray, thumb_q: np.ndarray, config: ReachConfig = ReachConfig()
) -> np.ndarray:
    """(B,) whether the hand at each (B, 4, 4) palm pose, with its thumb at (rotation,
    flexion) `thumb_q` (2,) or (B, 2), stays above the table."""
    keypoints = keypoints_in_base(wrists, thumb_q)  # the thumb tip is the last keypoint
    hand_clear = keypoints[..., :-1, 2].min(axis=1) > config.table_z + config.table_clearance
    return hand_clear & (keypoints[..., -1, 2] > config.table_z + config.thumb_table_clearance)


def rotation_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Geodesic angle between rotation parts of 4x4 poses (broadcasting)."""
    return rotation_angle(a[..., :3, :3], b[..., :3, :3])


def thumb_post_clear(
    wrists: np.ndarray, thumb_rotation: np.ndarray, config: ReachConfig = ReachConfig()
) -> np.ndarray:
    """(B,) whether the opposed, unflexed thumb (rotation `thumb_rotation`, (B,) or scalar) of
    a hand at each (B, 4, 4) palm pose keeps its tip above `thumb_post_clearance`."""
    wrists = np.asarray(wrists, dtype=np.float64)
    rotation = np.broadcast_to(np.asarray(thumb_rotation, dtype=np.float64), (len(wrists),))
    thumb = np.stack([rotation, np.zeros(len(wrists))], axis=1)
    tips = keypoints_in_base(wrists, thumb)[:, -1]
    return tips[:, 2] > config.table_z + config.thumb_post_clearance
