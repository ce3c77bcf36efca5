"""The hand-closure label: the Ability hand's fingers and the panda's gripper."""

from __future__ import annotations

import numpy as np

from policies.task.closure import closure_fraction, is_closed
from sim.robots.specs import get_robot_spec


def test_ability_closure_reads_the_four_fingers_not_the_thumb() -> None:
    spec = get_robot_spec("xarm7_ability")
    preshape = np.array([-1.8, 0.3, 0.3, 0.3, 0.3, 1.3])  # thumb flexed, fingers open
    controller_grip = np.array([-1.49, 0.79, 0.79, 0.79, 0.79, 0.1])
    scripted_grip = np.array([-1.8, 1.6, 1.6, 1.6, 1.6, 0.3])
    assert list(is_closed(spec, np.stack([preshape, controller_grip, scripted_grip]))) == [
        False, True, True]
    assert closure_fraction(spec, np.zeros(6)) == 0.0


def test_a_parallel_gripper_closes_towards_its_lower_limit() -> None:
    spec = get_robot_spec("panda")
    assert not is_closed(spec, np.array([0.04])) and is_closed(spec, np.array([0.0]))
