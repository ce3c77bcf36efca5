"""The shared rotation conversions against each other, closed forms and Pinocchio."""

import numpy as np
import pinocchio as pin
import pytest

from protocol.errors import ProtocolError
from protocol.rotations import (
    InvalidRotation,
    angle_between,
    angle_of,
    as_quaternion,
    axis_angle_to_matrix,
    check_rotation,
    matrix_to_quaternion,
    quaternion_from_rotvec,
    quaternion_multiply,
    quaternion_to_matrix,
    rotation_vector,
    slerp,
)


@pytest.mark.parametrize("seed", range(20))
def test_round_trip_and_angles_match_pinocchio(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # Angles near pi and near 0 are where naive conversions lose precision.
    angle = {0: np.pi - 1e-6, 1: 1e-7}.get(seed % 5, rng.uniform(0, np.pi))
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    matrix = axis_angle_to_matrix(axis, angle)
    np.testing.assert_allclose(matrix, pin.exp3(axis * angle), atol=1e-12)
    q = matrix_to_quaternion(matrix)
    assert q[0] >= 0
    np.testing.assert_allclose(quaternion_to_matrix(q), matrix, atol=1e-9)
    np.testing.assert_allclose(quaternion_to_matrix(quaternion_from_rotvec(axis * angle)), matrix,
                               atol=1e-9)
    assert angle_of(matrix) == pytest.approx(angle, abs=1e-9)
    assert angle_between(np.eye(3), matrix) == pytest.approx(angle, abs=1e-9)
    assert np.linalg.norm(rotation_vector(matrix)) == pytest.approx(angle, abs=1e-6)


def test_closed_forms() -> None:
    quarter_z = quaternion_to_matrix([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    np.testing.assert_allclose(quarter_z @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(rotation_vector(quarter_z), [0, 0, np.pi / 2], atol=1e-12)
    np.testing.assert_allclose(rotation_vector(slerp(np.eye(3), quarter_z, 0.5)), [0, 0, np.pi / 4],
                               atol=1e-12)
    np.testing.assert_allclose(slerp(np.eye(3), quarter_z, 1.0), quarter_z, atol=1e-12)
    # Hamilton product: applying b then a is the matrix product a @ b.
    a, b = quaternion_from_rotvec([0.3, -0.2, 0.5]), quaternion_from_rotvec([-0.1, 0.7, 0.2])
    np.testing.assert_allclose(
        quaternion_to_matrix(quaternion_multiply(a, b)),
        quaternion_to_matrix(a) @ quaternion_to_matrix(b), atol=1e-12
    )


def test_bad_input_raises_one_protocol_error() -> None:
    for bad in ([0, 0, 0, 0], [1, 0, 0], [np.nan, 0, 0, 1]):
        with pytest.raises(InvalidRotation):
            as_quaternion(bad)
    with pytest.raises(InvalidRotation, match="proper rotation"):
        matrix_to_quaternion(np.ones((3, 3)))
    with pytest.raises(InvalidRotation, match="proper rotation"):
        check_rotation(np.diag([1.0, 1.0, -1.0]))  # a reflection
    with pytest.raises(ProtocolError):
        check_rotation(np.eye(4))
    np.testing.assert_array_equal(check_rotation(list(np.eye(3).reshape(-1))), np.eye(3))
