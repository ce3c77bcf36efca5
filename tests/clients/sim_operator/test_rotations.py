"""Rotation helpers against each other and against closed forms."""

import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.rotations import (
    axis_angle_to_matrix,
    matrix_to_quaternion,
    quaternion_to_matrix,
    rotation_angle,
    rotation_vector,
    slerp,
)


@pytest.mark.parametrize("seed", range(20))
def test_quaternion_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    # Include angles near pi, where naive conversions lose precision.
    angle = np.pi - 1e-4 if seed % 5 == 0 else rng.uniform(0, np.pi)
    matrix = axis_angle_to_matrix(rng.normal(size=3), angle)
    assert np.allclose(quaternion_to_matrix(matrix_to_quaternion(matrix)), matrix, atol=1e-9)
    assert rotation_angle(np.eye(3), matrix) == pytest.approx(angle, abs=1e-6)


def test_closed_forms() -> None:
    quarter_z = quaternion_to_matrix([np.cos(np.pi / 4), 0, 0, np.sin(np.pi / 4)])
    assert np.allclose(quarter_z @ [1, 0, 0], [0, 1, 0])
    assert np.allclose(rotation_vector(quarter_z), [0, 0, np.pi / 2])
    half = slerp(np.eye(3), quarter_z, 0.5)
    assert np.allclose(rotation_vector(half), [0, 0, np.pi / 4])
    assert np.allclose(slerp(np.eye(3), quarter_z, 1.0), quarter_z)


def test_bad_input() -> None:
    with pytest.raises(SimOperatorError):
        quaternion_to_matrix([0, 0, 0, 0])
    with pytest.raises(SimOperatorError):
        matrix_to_quaternion(np.ones((3, 3)))
