"""Rotations in the wire's conventions (numpy only): quaternions are ``[w, x, y, z]``, matrices
are 3x3 and act on column vectors.

This is the one home of these conversions: the bridges, the simulated operator, the simulator's
teleop code and the policies all import protocol, so a convention fixed here (scalar first,
``w >= 0`` after a matrix conversion) is the same everywhere a pose crosses the wire.
Bad input raises `InvalidRotation`; callers that own a friendlier error wrap it.
"""

from __future__ import annotations

import numpy as np

from protocol.errors import ProtocolError

_TINY = 1e-12


class InvalidRotation(ProtocolError):
    """Not a quaternion or not a proper rotation matrix."""

    code = "invalid"


def as_quaternion(q: np.ndarray | list[float]) -> np.ndarray:
    """A unit ``[w, x, y, z]`` quaternion from anything with four finite, non-zero components."""
    quat = np.asarray(q, dtype=np.float64).reshape(-1)
    if quat.shape != (4,) or not np.all(np.isfinite(quat)):
        raise InvalidRotation(f"a quaternion is 4 finite numbers [w, x, y, z], got {q!r}")
    norm = float(np.linalg.norm(quat))
    if norm < 1e-9:
        raise InvalidRotation(f"quaternion has zero norm: {q!r}")
    return quat / norm


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = np.asarray(a, dtype=np.float64)
    bw, bx, by, bz = np.asarray(b, dtype=np.float64)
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
    if angle < _TINY:
        # First-order expansion: exact enough below 1e-12 rad and free of 0/0.
        return np.asarray(np.array([1.0, *(0.5 * vector)]) / np.sqrt(1.0 + 0.25 * angle * angle),
                          dtype=np.float64)
    axis = vector / angle
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * axis)])


def quaternion_to_matrix(q: np.ndarray | list[float]) -> np.ndarray:
    """3x3 rotation of a quaternion (renormalised first)."""
    w, x, y, z = as_quaternion(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def check_rotation(matrix: np.ndarray | list[float], tolerance: float = 1e-4) -> np.ndarray:
    """``matrix`` (3x3, or 9 row-major numbers) as a 3x3 array if it is a proper rotation."""
    m = np.asarray(matrix, dtype=np.float64)
    if m.shape == (9,):
        m = m.reshape(3, 3)
    if m.shape != (3, 3) or not np.all(np.isfinite(m)):
        raise InvalidRotation(f"a rotation is a finite 3x3 matrix, got shape {m.shape}")
    if np.abs(m @ m.T - np.eye(3)).max() > tolerance or abs(np.linalg.det(m) - 1.0) > tolerance:
        raise InvalidRotation("not a proper rotation matrix (orthonormal, determinant +1)")
    return m


def matrix_to_quaternion(matrix: np.ndarray, *, check: bool = True) -> np.ndarray:
    """Unit quaternion (``w >= 0``) of a rotation matrix, by Shepperd's method: it divides by the
    largest of the four candidate terms, so it stays accurate at every angle, 180° included.

    ``check=False`` skips the orthonormality test for hot paths whose matrices come from a
    solver that already guarantees it.
    """
    m = check_rotation(matrix) if check else np.asarray(matrix, dtype=np.float64)
    trace = float(np.trace(m))
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = np.array([0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s,
                      (m[1, 0] - m[0, 1]) / s])
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        q = np.empty(4)
        q[0] = (m[k, j] - m[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (m[j, i] + m[i, j]) / s
        q[1 + k] = (m[k, i] + m[i, k]) / s
    q /= np.linalg.norm(q)
    return q if q[0] >= 0 else -q


def axis_angle_to_matrix(axis: np.ndarray | list[float], angle: float) -> np.ndarray:
    """Rodrigues' formula; a zero axis or angle gives the identity."""
    a = np.asarray(axis, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if norm < _TINY or angle == 0.0:
        return np.eye(3)
    k = a / norm
    cross = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.asarray(np.eye(3) + np.sin(angle) * cross + (1 - np.cos(angle)) * cross @ cross,
                      dtype=np.float64)


def rotation_vector(matrix: np.ndarray) -> np.ndarray:
    """Axis times angle (radians, in [0, pi]) of a rotation matrix."""
    quat = matrix_to_quaternion(matrix)
    sin_half = float(np.linalg.norm(quat[1:]))
    if sin_half < _TINY:
        return np.zeros(3)
    return np.asarray(quat[1:] / sin_half * (2.0 * np.arctan2(sin_half, quat[0])), dtype=np.float64)


def angle_of(matrix: np.ndarray) -> float:
    """Angle in radians of a rotation matrix (0 for the identity), accurate near 0 and pi:
    arccos of the trace loses precision at small angles, the skew part restores it."""
    m = np.asarray(matrix, dtype=np.float64)
    cos = np.clip((np.trace(m) - 1.0) / 2.0, -1.0, 1.0)
    skew = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return float(np.arctan2(np.linalg.norm(skew) / 2.0, cos))


def angle_between(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (radians) of the rotation taking matrix ``a`` to matrix ``b``."""
    return angle_of(np.asarray(a, dtype=np.float64).T @ np.asarray(b, dtype=np.float64))


def slerp(a: np.ndarray, b: np.ndarray, fraction: float) -> np.ndarray:
    """Rotation ``fraction`` of the shortest way from matrix ``a`` to matrix ``b``."""
    rotvec = rotation_vector(np.asarray(a).T @ np.asarray(b))
    angle = float(np.linalg.norm(rotvec))
    if angle < _TINY:
        return np.asarray(a, dtype=np.float64).copy()
    return np.asarray(a @ axis_angle_to_matrix(rotvec / angle, angle * fraction), dtype=np.float64)
