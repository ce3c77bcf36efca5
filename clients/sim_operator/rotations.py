"""Quaternion and rotation helpers (numpy only; quaternions are ``[w, x, y, z]`` as on the wire)."""

from __future__ import annotations

import numpy as np

from clients.sim_operator.errors import SimOperatorError


def as_quaternion(q: np.ndarray | list[float]) -> np.ndarray:
    """A unit ``[w, x, y, z]`` quaternion from anything quaternion-shaped."""
    quat = np.asarray(q, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(quat)) if quat.shape == (4,) else 0.0
    if quat.shape != (4,) or not np.isfinite(norm) or norm < 1e-9:
        raise SimOperatorError(f"not a quaternion: {q!r}")
    return quat / norm


def quaternion_to_matrix(q: np.ndarray | list[float]) -> np.ndarray:
    w, x, y, z = as_quaternion(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a rotation matrix (Shepperd's method, stable for all angles)."""
    m = np.asarray(matrix, dtype=np.float64)
    check_rotation(m)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [(m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s]
    quat = as_quaternion(q)
    return quat if quat[0] >= 0 else -quat


def check_rotation(matrix: np.ndarray, tolerance: float = 1e-4) -> np.ndarray:
    """``matrix`` if it is a proper 3x3 rotation, else a clear error."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise SimOperatorError(f"a rotation must be a finite 3x3 matrix, got shape {m.shape}")
    if np.abs(m @ m.T - np.eye(3)).max() > tolerance or abs(np.linalg.det(m) - 1.0) > tolerance:
        raise SimOperatorError("matrix is not a proper rotation (orthonormal, det +1)")
    return m


def axis_angle_to_matrix(axis: np.ndarray | list[float], angle: float) -> np.ndarray:
    """Rodrigues' formula; a zero axis gives the identity."""
    a = np.asarray(axis, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if norm < 1e-12 or angle == 0.0:
        return np.eye(3)
    k = a / norm
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """Axis * angle (radians, in [0, pi]) of a rotation matrix."""
    quat = matrix_to_quaternion(matrix)
    sin_half = float(np.linalg.norm(quat[1:]))
    if sin_half < 1e-12:
        return np.zeros(3)
    angle = 2.0 * np.arctan2(sin_half, quat[0])
    return quat[1:] / sin_half * angle


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (radians) of the rotation taking matrix ``a`` to matrix ``b``."""
    return float(np.linalg.norm(rotation_vector(a.T @ b)))


def slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Spherical interpolation between rotation matrices (shortest way)."""
    return a @ _scaled(rotation_vector(a.T @ b), fraction)


def _scaled(rotvec: np.ndarray, fraction: float) -> np.ndarray:
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-12:
        return np.eye(3)
    return axis_angle_to_matrix(rotvec / angle, angle * fraction)
