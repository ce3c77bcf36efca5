import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import STRATEGIES, get_strategy, object_half_height
from protocol.rotations import angle_between, axis_angle_to_matrix, check_rotation

Z = [0.0, 0.0, 1.0]


def test_parallel_gripper_turns_the_least_to_face_a_box() -> None:
    panda = get_strategy("panda")
    for yaw, expected in ((0.3, 0.3), (1.4, 1.4 - np.pi / 2), (-2.0, -2.0 + np.pi / 2),
                          (np.pi, 0.0)):
        position, rotation = panda.grasp_pose(np.array([0.45, 0.0, 0.03]),
                                              axis_angle_to_matrix(Z, yaw))
        turned = angle_between(panda.palm_rotation, rotation)
        assert turned == pytest.approx(abs(expected), abs=1e-9)
        assert turned <= np.pi / 4 + 1e-9
        assert np.allclose(position[:2], [0.45, 0.0])  # straight above the centre
        assert np.allclose(panda.pregrasp(position, rotation), position)  # comes straight down


def test_ability_side_grasp_comes_in_from_the_robot_side_palm_first() -> None:
    ability = get_strategy("xarm7_ability")
    for centre in (np.array([0.45, 0.12, 0.04]), np.array([0.42, -0.1, 0.025])):
        position, rotation = ability.grasp_pose(centre, axis_angle_to_matrix(Z, 1.0))
        check_rotation(rotation)
        radial = np.append(centre[:2] / np.linalg.norm(centre[:2]), 0.0)
        palm_normal, fingers = rotation[:, 1], rotation[:, 2]
        assert np.allclose(palm_normal, radial)  # the palm faces the object, away from the robot
        assert fingers[2] < 0  # fingers tilted down: the forearm stays off the table
        # The object's centre sits in front of the palm; the pre-grasp is further back.
        in_hand = rotation.T @ (centre - position)
        assert in_hand[1] > 0.025 and in_hand[2] > 0.075
        pregrasp = ability.pregrasp(position, rotation)
        assert np.linalg.norm(pregrasp[:2]) < np.linalg.norm(position[:2])
        # No open fingertip goes more than the allowed brush below the table.
        for tip in ability.low_points:
            assert (position + rotation @ tip)[2] >= ability.min_height - 1e-9
    assert ability.hand_open[1] == ability.hand_preshape[1]  # releasing keeps the thumb opposed


def test_grasps_keep_the_hand_off_the_table() -> None:
    for strategy in STRATEGIES.values():
        position, rotation = strategy.grasp_pose(np.array([0.45, 0.0, 0.001]), np.eye(3))
        for point in strategy.low_points:
            assert (position + rotation @ point)[2] >= strategy.min_height - 1e-9


def test_half_height_and_unknown_robot() -> None:
    assert object_half_height(np.array([0.4, 0.0, 0.03])) == pytest.approx(0.03)
    assert object_half_height(np.array([0.4, 0.0, -0.2])) > 0
    with pytest.raises(SimOperatorError):
        get_strategy("ur5")


def test_hover_over_keeps_the_wrist_and_holds_the_open_hand_clear_of_the_top() -> None:
    fingers_down = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # xArm rest
    centre = np.array([0.44, 0.04, 0.02])
    top = 2 * centre[2]
    for strategy in STRATEGIES.values():
        for rotation in (fingers_down, strategy.palm_rotation):
            position = strategy.hover_over(centre, rotation, 0.05)
            # The hand's grasp centre is straight above the object's centre...
            grasp_centre = position + rotation @ strategy.centre_in_hand
            assert np.allclose(grasp_centre[:2], centre[:2])
            # ...and the lowest open-hand point 5 cm over its top, not lower.
            lowest = min((position + rotation @ p)[2] for p in strategy.low_points)
            assert lowest == pytest.approx(top + 0.05)
    # A taller object is hovered over higher.
    ability = get_strategy("xarm7_ability")
    low = ability.hover_over(centre, fingers_down, 0.05)
    high = ability.hover_over(centre + [0.0, 0.0, 0.03], fingers_down, 0.05)
    assert high[2] - low[2] == pytest.approx(0.06)
