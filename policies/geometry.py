"""Small rigid-body helpers shared by the switcher and the grasp policy (numpy).

Poses cross package boundaries as 7-vectors ``[x, y, z, qw, qx, qy, qz]`` (the workcell's
`ee_pose` layout) or 4x4 homogeneous matrices. Networks see rotations as the first two columns
of the rotation matrix (the continuous "6D" representation of Zhou et al., CVPR 2019): unlike
quaternions it has no sign ambiguity and no discontinuity, so a regression target is unique.
"""

from __future__ import annotations

import numpy as np

from policies.errors import PolicyInputError
from sim.teleop.transforms import matrix_to_quaternion

# (3, 3) -> (4,) wxyz with w >= 0: the teleop kinematics' conversion, under the name policies use
# (an assignment, so that it is this module's export for the strict checks as well).
matrix_to_quat_wxyz = matrix_to_quaternion


def quat_wxyz_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def pose7_to_matrix(pose: np.ndarray) -> np.ndarray:
    """(..., 7) [xyz, wxyz] -> (..., 4, 4)."""
    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape[-1] != 7:
        raise PolicyInputError(f"a pose has 7 entries (xyz + wxyz), got shape {pose.shape}")
    out = np.zeros(pose.shape[:-1] + (4, 4))
    out[..., :3, :3] = quat_wxyz_to_matrix(pose[..., 3:])
    out[..., :3, 3] = pose[..., :3]
    out[..., 3, 3] = 1.0
    return out


def matrix_to_pose7(t: np.ndarray) -> np.ndarray:
    """(4, 4) -> (7,) [xyz, wxyz]."""
    t = np.asarray(t, dtype=np.float64)
    return np.concatenate([t[:3, 3], matrix_to_quat_wxyz(t[:3, :3])])


def rotation_to_6d(r: np.ndarray) -> np.ndarray:
    """(..., 3, 3) -> (..., 6): the first two columns, column-major."""
    r = np.asarray(r)
    return np.concatenate([r[..., :, 0], r[..., :, 1]], axis=-1)


def rotation_from_6d(v: np.ndarray) -> np.ndarray:
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt (any non-degenerate 6-vector maps to a rotation)."""
    v = np.asarray(v, dtype=np.float64)
    a, b = v[..., :3], v[..., 3:]
    x = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b - np.sum(x * b, axis=-1, keepdims=True) * x
    y = b / np.linalg.norm(b, axis=-1, keepdims=True)
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def rotation_angle(r_a: np.ndarray, r_b: np.ndarray) -> np.ndarray:
    """Geodesic angle (radians) between rotation matrices, broadcasting over leading dims."""
    rel = np.swapaxes(r_a, -1, -2) @ r_b
    cos = (np.trace(rel, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def look_at(
    eye: np.ndarray, target: np.ndarray, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> np.ndarray:
    """4x4 pose of a camera at `eye` looking at `target` (+z forward, +x right, +y down)."""
    eye, target, up_ = (np.asarray(a, dtype=np.float64) for a in (eye, target, up))
    forward = target - eye
    forward /= np.linalg.norm(forward)
    right = np.cross(forward, up_)
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    out = np.eye(4)
    out[:3, :3] = np.stack([right, down, forward], axis=1)
    out[:3, 3] = eye
    return out


def transform_points(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply 4x4 `t` to (..., 3) points."""
    return points @ t[:3, :3].T + t[:3, 3]


def interpolate_pose(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """4x4 pose a fraction `t` from `a` to `b`: linear position, rotation along the geodesic."""
    from scipy.spatial.transform import Rotation, Slerp

    out = np.eye(4)
    out[:3, 3] = (1 - t) * a[:3, 3] + t * b[:3, 3]
    slerp = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))
    out[:3, :3] = slerp([t]).as_matrix()[0]
    return out
