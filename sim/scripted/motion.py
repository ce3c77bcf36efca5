"""Cartesian motion primitives for scripted controllers: pose interpolation and hand ramps."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp


def make_pose(rotation: np.ndarray, position: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform."""
    pose = np.eye(4)
    pose[:3, :3] = rotation
    pose[:3, 3] = position
    return pose


def pose7_to_matrix(pose7: np.ndarray) -> np.ndarray:
    """(7,) xyz + wxyz -> 4x4."""
    w, x, y, z = pose7[3:]
    return make_pose(Rotation.from_quat([x, y, z, w]).as_matrix(), pose7[:3])


def yaw_rotation(yaw: float) -> np.ndarray:
    """Rotation by `yaw` about +z."""
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def interpolate_pose(start: np.ndarray, end: np.ndarray, fraction: float) -> np.ndarray:
    """Straight line in position, slerp in orientation; `fraction` in [0, 1]."""
    f = float(np.clip(fraction, 0.0, 1.0))
    rotations = Rotation.from_matrix(np.stack([start[:3, :3], end[:3, :3]]))
    rotation = Slerp([0.0, 1.0], rotations)([f]).as_matrix()[0]
    return make_pose(rotation, (1.0 - f) * start[:3, 3] + f * end[:3, 3])


def smoothstep(fraction: float) -> float:
    """Ease-in/ease-out profile so segments start and end at rest."""
    f = float(np.clip(fraction, 0.0, 1.0))
    return f * f * (3.0 - 2.0 * f)


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(position error in m, orientation error in rad) between two 4x4 poses."""
    dp = float(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    dr = Rotation.from_matrix(a[:3, :3].T @ b[:3, :3]).magnitude()
    return dp, float(dr)
