"""The xArm7 + Ability agent stays finite and bounded under long streams of hand+arm targets.

Upstream's URDF <mimic> tendons make SAPIEN 3.0.3 go NaN within a few steps once the hand is
driven; our agent drops them and couples the fingers in the controller. This drives arm and
hand for thousands of control steps, including full closures and openings, and checks every
step.
"""

from __future__ import annotations

import numpy as np
import pytest

STEPS = 2000


def _smooth_targets(spec, rng: np.random.Generator, steps: int):
    """Targets that move to a new random goal every 40 steps at bounded speed; every third
    goal closes the hand fully, every third opens it fully."""
    lower, upper = spec.action_lower, spec.action_upper
    arm_centre = np.asarray(spec.rest_arm_q)
    action = spec.rest_action.copy()
    goal = action.copy()
    for step in range(steps):
        if step % 40 == 0:
            k = step // 40
            goal[:7] = arm_centre + rng.uniform(-0.6, 0.6, 7)
            hand_lo, hand_hi = lower[7:], upper[7:]
            if k % 3 == 0:  # full power grasp: fingers and thumb flexion at their limits
                goal[7:] = np.where(np.arange(6) == 0, hand_lo, hand_hi)
            elif k % 3 == 1:
                goal[7:] = np.where(np.arange(6) == 0, hand_hi, hand_lo)
            else:
                goal[7:] = rng.uniform(hand_lo, hand_hi)
        action = action + np.clip(goal - action, -0.08, 0.08)
        yield np.clip(action, lower, upper)


@pytest.mark.slow
def test_arm_and_hand_driven_for_thousands_of_steps_stay_finite_and_bounded(workcell) -> None:
    cell = workcell("pick_place")
    spec = cell.spec
    obs = cell.reset(0)
    robot = cell.env.agent.robot
    limits = robot.get_qlimits()[0].numpy()
    slack = 0.05  # PhysX enforces joint limits softly
    max_speed = 0.0
    closures = 0
    for action in _smooth_targets(spec, np.random.default_rng(0), STEPS):
        obs = cell.step(action)  # raises NonFiniteStateError on NaN/inf
        assert np.all(np.isfinite(obs.qpos)) and np.all(np.isfinite(obs.qvel))
        assert np.all(obs.qpos >= limits[:, 0] - slack) and np.all(obs.qpos <= limits[:, 1] + slack)
        max_speed = max(max_speed, float(np.abs(obs.qvel).max()))
        closures += bool(np.all(obs.hand_q[1:5] > 1.8))
    assert obs.step == STEPS
    assert max_speed < 20.0  # rad/s: no explosion
    assert closures > 100  # the hand really was driven to full closure, many times
    # The last target is tracked: no drift, no stuck joints.
    for _ in range(40):
        obs = cell.step(action)
    assert np.allclose(obs.arm_q, action[:7], atol=0.03)
