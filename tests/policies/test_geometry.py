import numpy as np
from scipy.spatial.transform import Rotation

from policies.geometry import (
    matrix_to_pose7,
    pose7_to_matrix,
    quat_wxyz_to_matrix,
    rotation_from_6d,
    rotation_to_6d,
)


def test_quaternion_matches_scipy_and_round_trips() -> None:
    rotations = Rotation.random(20, random_state=0)
    xyzw = rotations.as_quat()
    wxyz = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    assert np.allclose(quat_wxyz_to_matrix(wxyz), rotations.as_matrix(), atol=1e-12)
    for m in rotations.as_matrix():
        pose = np.eye(4)
        pose[:3, :3] = m
        pose[:3, 3] = [0.1, -0.2, 0.3]
        assert np.allclose(pose7_to_matrix(matrix_to_pose7(pose)), pose, atol=1e-9)


def test_6d_rotation_round_trip_and_projection() -> None:
    matrices = Rotation.random(10, random_state=1).as_matrix()
    assert np.allclose(rotation_from_6d(rotation_to_6d(matrices)), matrices, atol=1e-12)
    noisy = rotation_to_6d(matrices) + np.random.default_rng(0).normal(0, 0.1, (10, 6))
    projected = rotation_from_6d(noisy)
    assert np.allclose(projected @ np.swapaxes(projected, 1, 2), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(projected), 1.0)
