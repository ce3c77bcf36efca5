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


def test_ability_hand_reaches_out_through_the_object_and_sits_on_its_top() -> None:
    ability = get_strategy("xarm7_ability")
    for centre in (np.array([0.45, 0.12, 0.04]), np.array([0.42, -0.1, 0.025])):
        position, rotation = ability.grasp_pose(centre, axis_angle_to_matrix(Z, 1.0))
        fingers = rotation[:, 2]
        radial = centre[:2] / np.linalg.norm(centre[:2])
        assert np.allclose(fingers[:2], radial) and abs(fingers[2]) < 1e-9
        assert rotation[2, 1] == pytest.approx(-1.0)  # palm normal straight down
        # The palm is nearer the robot than the object, along the same ray, above its top.
        assert np.linalg.norm(position[:2]) < np.linalg.norm(centre[:2])
        assert position[2] > 2 * centre[2]
    assert ability.open_posture[1] == ability.preshape[1]  # releasing keeps the thumb opposed
