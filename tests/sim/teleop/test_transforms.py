"""Pose helpers: validation, inversion, quaternions (checked against Pinocchio), angles."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim.teleop.errors import InvalidPoseError
from sim.teleop.transforms import (
    as_pose,
    invert_pose,
    make_pose,
    matrix_to_quaternion,
    pose_from_position_quaternion,
    quaternion_to_matrix,
    rotation_angle,
)


def _random_rotations(n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(0)
    rotations = [pin.exp3(rng.normal(size=3)) for _ in range(n)]
    # Near-180-degree turns are where naive quaternion extraction breaks down.
    rotations += [pin.exp3(np.array(axis) * (np.pi - 1e-9)) for axis in np.eye(3)]
    return rotations


def test_quaternions_agree_with_pinocchio_and_round_trip() -> None:
    for rotation in _random_rotations(20):
        q = matrix_to_quaternion(rotation)
        assert q[0] >= 0 and np.linalg.norm(q) == pytest.approx(1.0)
        expected = pin.Quaternion(q[0], q[1], q[2], q[3]).toRotationMatrix()  # (w, x, y, z)
        np.testing.assert_allclose(quaternion_to_matrix(q), expected, atol=1e-12)
        np.testing.assert_allclose(quaternion_to_matrix(q), rotation, atol=1e-9)


def test_pose_from_unnormalised_quaternion_and_inverse() -> None:
    pose = pose_from_position_quaternion(np.array([0.1, 0.2, 0.3]), np.array([2.0, 0.0, 0.0, 2.0]))
    np.testing.assert_allclose(pose[:3, :3], pin.exp3(np.array([0.0, 0.0, np.pi / 2])), atol=1e-12)
    np.testing.assert_allclose(invert_pose(pose) @ pose, np.eye(4), atol=1e-12)


def test_rotation_angle_small_and_large() -> None:
    for angle in (0.0, 1e-7, 0.3, 2.0, np.pi - 1e-6):
        rotation = pin.exp3(np.array([0.0, angle, 0.0]))
        assert rotation_angle(rotation) == pytest.approx(angle, abs=1e-9)


def test_as_pose_rejects_what_is_not_a_rigid_transform() -> None:
    good = make_pose(pin.exp3(np.array([0.1, 0.2, 0.3])), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(as_pose(good), good)
    with pytest.raises(InvalidPoseError, match="4x4"):
        as_pose(np.eye(3))
    with pytest.raises(InvalidPoseError, match="non-finite"):
        as_pose(np.full((4, 4), np.inf))
    bad_row = good.copy()
    bad_row[3, 0] = 1.0
    with pytest.raises(InvalidPoseError, match="last row"):
        as_pose(bad_row)
    mirrored = good.copy()
    mirrored[:3, 0] *= -1.0
    with pytest.raises(InvalidPoseError, match="reflection"):
        as_pose(mirrored)
    with pytest.raises(InvalidPoseError, match="zero norm"):
        quaternion_to_matrix(np.zeros(4))
