import numpy as np

from policies.grasp.reach import solve_pose, table_clear
from sim.teleop.ik import ArmIK

IK = ArmIK.for_robot("xarm7_ability")
PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def test_converges_to_a_pose_the_arm_can_reach() -> None:
    rest = np.asarray(IK.spec.rest_arm_q)
    q_goal = rest + np.array([0.3, 0.2, -0.2, 0.3, 0.2, -0.2, 0.4])
    target = IK.forward(q_goal)
    result = solve_pose(IK, target, rest)
    assert result.converged and result.position_error < 0.004
    assert np.allclose(IK.forward(result.q)[:3, 3], target[:3, 3], atol=0.004)
    assert np.all(result.q >= IK.lower) and np.all(result.q <= IK.upper)


def test_does_not_claim_a_pose_out_of_reach() -> None:
    target = np.eye(4)
    target[:3, :3] = PALM_DOWN
    target[:3, 3] = [1.5, 0.0, 0.3]
    assert not solve_pose(IK, target, np.asarray(IK.spec.rest_arm_q)).converged


def test_table_clearance_of_a_palm_down_hand() -> None:
    wrists = np.tile(np.eye(4), (2, 1, 1))
    wrists[:, :3, :3] = PALM_DOWN
    wrists[0, :3, 3] = [0.4, 0.0, 0.2]
    wrists[1, :3, 3] = [0.4, 0.0, 0.01]  # the palm block would be under the table top
    assert table_clear(wrists, np.array([-1.2, 0.8])).tolist() == [True, False]


def test_the_thumb_may_stand_on_the_table_but_not_dig_into_it() -> None:
    from policies.grasp.reach import ReachConfig

    wrists = np.tile(np.eye(4), (1, 1, 1))
    wrists[:, :3, :3] = PALM_DOWN
    # Palm 5 cm up: an opposed, unflexed thumb reaches ~2 cm below.
    wrists[0, :3, 3] = [0.4, 0.0, 0.075]
    thumb = np.array([-1.8, 0.0])
    assert table_clear(wrists, thumb).tolist() == [True]
    assert table_clear(wrists, thumb, ReachConfig(thumb_table_clearance=0.0)).tolist() == [False]
    wrists[0, 2, 3] = 0.04
    assert table_clear(wrists, thumb).tolist() == [False]


def test_the_thumb_post_must_not_stand_deep_in_the_table_at_the_grasp() -> None:
    from policies.grasp.reach import thumb_post_clear

    wrists = np.tile(np.eye(4), (2, 1, 1))
    wrists[:, :3, :3] = PALM_DOWN
    # Post tip (~9.5 cm below the palm origin) just under the top.
    wrists[0, :3, 3] = [0.4, 0.0, 0.09]
    wrists[1, :3, 3] = [0.4, 0.0, 0.06]  # 3.5 cm into the table
    assert thumb_post_clear(wrists, -1.8).tolist() == [True, False]
    # A thumb beside the palm (not opposed) stands out of nothing.
    assert thumb_post_clear(wrists, 0.0).tolist() == [True, True]
