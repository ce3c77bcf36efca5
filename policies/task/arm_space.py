"""The space the policy moves the arm in: end-effector motions, turned into joint targets by IK.

The policy's output is absolute joint targets, but its network predicts where the end effector
goes: per step of the chunk, the motion from the pose of the arm targets in force (their forward
kinematics) to the pose of the demonstrated targets, as a translation (m, base frame) and a
rotation vector (rad, base-frame axes). The same reach to an object is one Cartesian motion
wherever the arm is, but a different joint motion in every configuration (the Jacobian's
inverse), which a few dozen demonstrations do not teach (trained on joint increments, our first
policies reached none of their tuning seeds: docs/benchmarks.md, "Task policy"). At run time
the target pose goes through one step of the teleoperation's own
differential IK from the targets in force (`sim.teleop.ik.ArmIK`), as an operator's hand does:
the joint targets respect the joint and velocity limits, and the redundant degree of freedom
follows the IK's posture rule, which is also what made the demonstrations' joint motions.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from policies.errors import PolicyInputError
from sim.teleop.errors import TeleopError

MOTION_DIM = 6  # translation + rotation vector


class ArmSpace:
    """Forward kinematics, motions and IK of one robot's arm."""

    def __init__(self, robot: str) -> None:
        from sim.robots.specs import get_robot_spec
        from sim.teleop.ik import ArmIK

        self.spec = get_robot_spec(robot)
        self.ik = ArmIK.for_robot(robot)
        self.dt = self.spec.control_dt

    def poses(self, arm_q: np.ndarray) -> np.ndarray:
        """(..., 4, 4) end-effector poses of (..., n_arm) joint vectors."""
        q = np.asarray(arm_q, dtype=np.float64)
        flat = q.reshape(-1, q.shape[-1])
        return np.stack([self.ik.forward(row) for row in flat]).reshape(*q.shape[:-1], 4, 4)

    def motions(self, base_q: np.ndarray, target_q: np.ndarray) -> np.ndarray:
        """(..., 6) motion from the pose of `base_q` to that of `target_q` (broadcasting)."""
        base, target = self.poses(base_q), self.poses(target_q)
        base, target = np.broadcast_arrays(base, target)
        return motion_between(base, target)

    def target_pose(self, base_q: np.ndarray, motion: np.ndarray) -> np.ndarray:
        """4x4 pose `motion` away from the pose of joints `base_q`."""
        return apply_motion(self.ik.forward(np.asarray(base_q, dtype=np.float64)), motion)

    def joints_towards(self, command_q: np.ndarray, pose: np.ndarray) -> np.ndarray:
        """The arm targets one control step from `command_q` towards `pose` (NaN if the IK
        fails: the caller's validation refuses the action, nothing crashes)."""
        try:
            return self.ik.step(np.asarray(command_q, dtype=np.float64), pose, self.dt)
        except (TeleopError, ValueError):
            return np.full(len(self.spec.arm_joint_names), np.nan)


def motion_between(base: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(..., 6) translation and rotation vector taking (..., 4, 4) `base` to `target`."""
    translation = target[..., :3, 3] - base[..., :3, 3]
    relative = target[..., :3, :3] @ np.swapaxes(base[..., :3, :3], -1, -2)
    flat = relative.reshape(-1, 3, 3)
    rotvec = Rotation.from_matrix(flat).as_rotvec().reshape(*relative.shape[:-2], 3)
    return np.concatenate([translation, rotvec], axis=-1)


def apply_motion(base: np.ndarray, motion: np.ndarray) -> np.ndarray:
    """4x4 pose `motion` (6,) away from 4x4 `base`."""
    motion = np.asarray(motion, dtype=np.float64)
    if motion.shape != (MOTION_DIM,):
        raise PolicyInputError(f"an arm motion has {MOTION_DIM} entries, got {motion.shape}")
    out = np.eye(4)
    out[:3, :3] = Rotation.from_rotvec(motion[3:]).as_matrix() @ base[:3, :3]
    out[:3, 3] = base[:3, 3] + motion[:3]
    return out


def mean_pose(poses: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """The weighted mean of (n, 4, 4) poses: positions averaged, rotations by the chordal mean
    (the weighted sum of matrices projected back onto the rotations)."""
    w = np.asarray(weights, dtype=np.float64)
    w = w / w.sum()
    out = np.eye(4)
    out[:3, 3] = np.einsum("n,ni->i", w, poses[:, :3, 3])
    summed = np.einsum("n,nij->ij", w, poses[:, :3, :3])
    if not (np.all(np.isfinite(summed)) and np.all(np.isfinite(out[:3, 3]))):
        return np.full((4, 4), np.nan)  # no mean of a non-finite pose (the SVD would not converge)
    u, _, vt = np.linalg.svd(summed)
    rotation = u @ vt
    if np.linalg.det(rotation) < 0:
        u[:, -1] *= -1
        rotation = u @ vt
    out[:3, :3] = rotation
    return out
