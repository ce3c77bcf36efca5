import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import STRATEGIES, get_strategy, object_half_height
from clients.sim_operator.rotations import axis_angle_to_matrix, rotation_angle

Z = [0.0, 0.0, 1.0]


def test_parallel_gripper_turns_the_least_to_face_a_box() -> None:
    panda = get_strategy("panda")
    for yaw, expected in ((0.3, 0.3), (1.4, 1.4 - np.pi / 2), (-2.0, -2.0 + np.pi / 2),
                          (np.pi, 0.0)):
        _, rotation = panda.grasp_pose(np.array([0.45, 0.0, 0.03]), axis_angle_to_matrix(Z, yaw))
        turned = rotation_angle(panda.palm_rotation, rotation)
        assert turned == pytest.approx(abs(expected), abs=1e-9)
        assert turned <= np.pi / 4 + 1e-9


def test_grasp_keeps_the_hand_off_the_table() -> None:
    for strategy in STRATEGIES.values():
        position, _ = strategy.grasp_pose(np.array([0.45, 0.0, 0.001]), np.eye(3))
        assert position[2] >= strategy.min_palm_height


def test_half_height_and_unknown_robot() -> None:
    assert object_half_height(np.array([0.4, 0.0, 0.03])) == pytest.approx(0.03)
    assert object_half_height(np.array([0.4, 0.0, -0.2])) > 0
    with pytest.raises(SimOperatorError):
        get_strategy("ur5")
