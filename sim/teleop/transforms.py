"""Small rigid-transform helpers shared by the teleop modules (4x4 homogeneous matrices).

Tandem's teleop code passes poses as 4x4 float64 matrices ``T_a_b`` (pose of frame b in frame a;
``p_a = T_a_b @ p_b``). Quaternions follow SAPIEN and the wire protocol: ``[w, x, y, z]``.
"""

from __future__ import annotations

import numpy as np

from sim.teleop.errors import InvalidPoseError

# float32 device quaternions turned into matrices are orthonormal to ~1e-7; anything far beyond
# that is a bug upstream (a scaled matrix, a transposed one), not noise worth hiding.
ORTHONORMAL_TOLERANCE = 1e-4


def as_pose(matrix: np.ndarray, name: str = "pose") -> np.ndarray:
    """`matrix` as a float64 4x4 rigid transform, or `InvalidPoseError` saying what is wrong."""
    pose = np.asarray(matrix, dtype=np.float64)
    if pose.shape != (4, 4):
        raise InvalidPoseError(f"{name} must be a 4x4 matrix, got shape {pose.shape}")
    if not np.all(np.isfinite(pose)):
        raise InvalidPoseError(f"{name} has non-finite entries")
    if np.abs(pose[3] - (0.0, 0.0, 0.0, 1.0)).max() > 1e-9:
        raise InvalidPoseError(f"{name} last row must be [0, 0, 0, 1], got {pose[3]}")
    assert_rotation(pose[:3, :3], name)
    return pose


def as_rotation(matrix: np.ndarray, name: str = "rotation") -> np.ndarray:
    """`matrix` as a float64 3x3 rotation, or `InvalidPoseError`."""
    rotation = np.asarray(matrix, dtype=np.float64)
    if rotation.shape != (3, 3):
        raise InvalidPoseError(f"{name} must be a 3x3 matrix, got shape {rotation.shape}")
    if not np.all(np.isfinite(rotation)):
        raise InvalidPoseError(f"{name} has non-finite entries")
    assert_rotation(rotation, name)
    return rotation


def assert_rotation(rotation: np.ndarray, name: str) -> None:
    """Raise `InvalidPoseError` unless `rotation` is orthonormal with determinant +1."""
    error = np.abs(rotation.T @ rotation - np.eye(3)).max()
    if error > ORTHONORMAL_TOLERANCE:
        raise InvalidPoseError(f"{name} rotation is not orthonormal (max |R^T R - I| = {error:.2e})")
    if np.linalg.det(rotation) < 0:
        raise InvalidPoseError(f"{name} rotation is a reflection (det < 0)")


def make_pose(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """The 4x4 transform with the given 3x3 rotation and 3-vector translation."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = translation
    return pose


def invert_pose(pose: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (cheaper and exacter than a general matrix inverse)."""
    rotation_t = pose[:3, :3].T
    return make_pose(rotation_t, -rotation_t @ pose[:3, 3])


def quaternion_to_matrix(quaternion_wxyz: np.ndarray) -> np.ndarray:
    """3x3 rotation of a (renormalised) ``[w, x, y, z]`` quaternion."""
    q = np.asarray(quaternion_wxyz, dtype=np.float64)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise InvalidPoseError(f"quaternion must be 4 finite numbers [w, x, y, z], got {q!r}")
    norm = np.linalg.norm(q)
    if norm < 1e-6:
        raise InvalidPoseError("quaternion has zero norm")
    w, x, y, z = q / norm
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """``[w, x, y, z]`` (w >= 0) of a 3x3 rotation matrix (Shepperd's method, stable everywhere)."""
    r = np.asarray(rotation, dtype=np.float64)
    trace = np.trace(r)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = np.array([0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s,
                      (r[1, 0] - r[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(r)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
        q = np.empty(4)
        q[0] = (r[k, j] - r[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (r[j, i] + r[i, j]) / s
        q[1 + k] = (r[k, i] + r[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def pose_from_position_quaternion(position: np.ndarray, quaternion_wxyz: np.ndarray) -> np.ndarray:
    """4x4 transform from a position and a ``[w, x, y, z]`` quaternion (the protocol's `Pose`)."""
    p = np.asarray(position, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidPoseError(f"position must be 3 finite numbers, got {p!r}")
    return make_pose(quaternion_to_matrix(quaternion_wxyz), p)


def rotation_angle(rotation: np.ndarray) -> float:
    """Angle in radians of a 3x3 rotation (0 for identity), robust near 0 and pi."""
    cos = np.clip((np.trace(rotation) - 1.0) / 2.0, -1.0, 1.0)
    # arccos loses precision near 0; the skew part restores it for small angles.
    skew = np.array([rotation[2, 1] - rotation[1, 2], rotation[0, 2] - rotation[2, 0],
                     rotation[1, 0] - rotation[0, 1]])
    return float(np.arctan2(np.linalg.norm(skew) / 2.0, cos))
