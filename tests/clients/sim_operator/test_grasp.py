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


def test_ability_top_grip_comes_down_on_the_top_fingers_forward_and_pitched_by_height() -> None:
    ability = get_strategy("xarm7_ability")
    grip = ability.top_grip
    assert grip is not None
    pitches = []
    for centre in (np.array([0.45, 0.12, 0.015]), np.array([0.42, -0.1, 0.03]),
                   np.array([0.5, 0.05, 0.045])):
        position, rotation = ability.grasp_pose(centre, axis_angle_to_matrix(Z, 1.0))
        check_rotation(rotation)
        radial = np.append(centre[:2] / np.linalg.norm(centre[:2]), 0.0)
        palm_normal, fingers = rotation[:, 1], rotation[:, 2]
        assert palm_normal[2] < -0.5  # the palm faces down onto the object
        # Fingers head away from the robot along the radial line (the object's yaw is ignored)
        # and point down by the pitch chosen for the object's height.
        heading = fingers[:2] / np.linalg.norm(fingers[:2])
        assert np.allclose(heading, radial[:2])
        pitch = float(np.arcsin(-fingers[2]))
        assert pitch == pytest.approx(grip.pitch(object_half_height(centre)))
        pitches.append(pitch)
        # The palm face stops just over the top: the object's extent along the normal, judged
        # from its height and a typical radius, plus the gap.
        in_hand = rotation.T @ (centre - position)
        top = centre[2] * abs(palm_normal[2]) + 0.025 * np.hypot(*palm_normal[:2])
        assert in_hand[1] == pytest.approx(grip.palm_surface + grip.palm_gap + top)
        assert in_hand[2] == pytest.approx(ability.centre_in_hand[2])  # along the fingers
        # The pre-grasp is back along the palm normal: above the grasp.
        pregrasp = ability.pregrasp(position, rotation)
        assert pregrasp[2] - position[2] > 0.05
        for tip in ability.low_points:
            assert (position + rotation @ tip)[2] >= ability.min_height - 1e-9
    # Steep over the low object, nearly flat over the tall one.
    assert pitches[0] == pytest.approx(grip.pitch_low)
    assert pitches[2] == pytest.approx(grip.pitch_tall)
    assert pitches[0] > pitches[1] > pitches[2]
    # The grip closes the fingers part-way (they cage, not fist) and keeps the thumb opposed.
    assert 0.4 < ability.hand_closed[0] < 0.8
    assert ability.hand_open[1] == ability.hand_preshape[1] == ability.hand_closed[1]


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


def test_a_controller_cages_with_the_trigger_part_way_and_grips_along_fully() -> None:
    from clients.sim_operator.assisted import GRIP_ALONG_TRIGGER
    from server.worker.assist.gestures import RELEASE_CLOSE_ABOVE
    from sim.teleop.trigger import TriggerMapping

    ability = get_strategy("xarm7_ability")
    mapping = TriggerMapping.for_robot("xarm7_ability")
    q = dict(zip(mapping.joint_names, mapping.hand_q(ability.trigger_closed), strict=True))
    # The fingers flex about 1 rad (a cage, not a fist), the thumb is opposed and flexed a little.
    for finger in ("index_q1", "middle_q1", "ring_q1", "pinky_q1"):
        assert 0.85 < q[finger] < 1.2
    assert q["thumb_q1"] < -1.5 and 0.2 < q["thumb_q2"] < 0.6
    # Gripping along while the policy holds presses past the level that arms the release.
    assert GRIP_ALONG_TRIGGER > RELEASE_CLOSE_ABOVE
    assert get_strategy("panda").trigger_closed == 1.0  # a parallel gripper shuts
