"""Rotation helpers on the wire's conventions (numpy only): quaternions are ``[w, x, y, z]``."""

from __future__ import annotations

import numpy as np

from clients.controller_bridge.errors import CalibrationError


def unit_quaternion(q: np.ndarray | list[float]) -> np.ndarray:
    quat = np.asarray(q, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(quat)) if quat.shape == (4,) else 0.0
    if not np.isfinite(norm) or norm < 1e-9:
        raise CalibrationError(f"not a quaternion: {q!r}")
    return quat / norm


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ])


def quaternion_from_rotvec(rotvec: np.ndarray) -> np.ndarray:
    """The rotation by ``|rotvec|`` radians about ``rotvec``."""
    vector = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(vector))
    if angle < 1e-12:
        return np.array([1.0, *(0.5 * vector)]) / np.sqrt(1.0 + 0.25 * angle * angle)
    axis = vector / angle
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])


def quaternion_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = unit_quaternion(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def matrix_to_quaternion(matrix: np.ndarray) -> np.ndarray:
    """Unit quaternion (w >= 0) of a proper rotation matrix (Shepperd's method)."""
    m = check_rotation(matrix)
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
    quat = unit_quaternion(q)
    return quat if quat[0] >= 0 else -quat


def check_rotation(matrix: np.ndarray | list[float], tolerance: float = 1e-4) -> np.ndarray:
    """``matrix`` (3x3, or 9 row-major numbers) if it is a proper rotation, else CalibrationError."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (9,):
        m = m.reshape(3, 3)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise CalibrationError(f"a rotation is 3x3 finite numbers, got shape {m.shape}")
    if not np.allclose(m @ m.T, np.eye(3), atol=tolerance) or np.linalg.det(m) < 0:
        raise CalibrationError("not a proper rotation matrix (orthonormal, determinant +1)")
    return m


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """3x3 rotation by ``angle`` radians about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross
