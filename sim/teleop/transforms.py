"""Small rigid-transform helpers shared by the teleop modules (4x4 homogeneous matrices).

Tandem's teleop code passes poses as 4x4 float64 matrices ``T_a_b`` (pose of frame b in frame a;
``p_a = T_a_b @ p_b``). Quaternions follow SAPIEN and the wire protocol: ``[w, x, y, z]``.
"""

from __future__ import annotations

import numpy as np

from protocol import rotations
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
        raise InvalidPoseError(
            f"{name} rotation is not orthonormal (max |R^T R - I| = {error:.2e})")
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
    try:
        return rotations.quaternion_to_matrix(quaternion_wxyz)
    except rotations.InvalidRotation as exc:
        raise InvalidPoseError(str(exc)) from exc


def matrix_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """``[w, x, y, z]`` (w >= 0) of a 3x3 rotation matrix. Unchecked: teleop matrices come from
    `as_rotation`/the solver already validated, and this sits on the per-step path."""
    return rotations.matrix_to_quaternion(rotation, check=False)


def pose_from_position_quaternion(position: np.ndarray, quaternion_wxyz: np.ndarray) -> np.ndarray:
    """4x4 transform from a position and a ``[w, x, y, z]`` quaternion (the protocol's `Pose`)."""
    p = np.asarray(position, dtype=np.float64)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InvalidPoseError(f"position must be 3 finite numbers, got {p!r}")
    return make_pose(quaternion_to_matrix(quaternion_wxyz), p)


def rotation_angle(rotation: np.ndarray) -> float:
    """Angle in radians of a 3x3 rotation (0 for identity), robust near 0 and pi."""
    return rotations.angle_of(rotation)

