"""The shipped pick_place policy loads for its task and robot, says what it learnt from, and
acts: finite actions within the limits, an uncertainty, NaN refused by its validation."""

from __future__ import annotations

import numpy as np

from policies.task.checkpoint import default_task_path, load_task_policy
from policies.task.policy import TaskPolicy
from tests.policies.task.tiny_data import SPEC, observation_of, tiny_demonstrations


def test_the_shipped_policy_is_small_and_says_what_it_learnt_from() -> None:
    ensemble, checkpoint = load_task_policy(None, "pick_place", "xarm7_ability")
    assert checkpoint.version.startswith("task-") and ensemble.spec.object_input == "points"
    assert ensemble.spec.fixtures == ("box",) and len(ensemble.members) == 5
    data = checkpoint.metadata["trained_on"]
    assert data["source"] == "storage" and set(data["by_mode"]) == {"teleop", "assist-manual"}
    assert checkpoint.metadata["held_out"]["closure_accuracy"] > 0.9
    assert default_task_path("pick_place").stat().st_size < 5_000_000  # small enough for git


def test_the_shipped_policy_acts_within_the_limits_and_says_how_sure_it_is() -> None:
    policy = TaskPolicy.load()
    frame = tiny_demonstrations(1)[0].frames[0]
    obs = observation_of(frame)
    policy.check_observation(obs)
    policy.reset()
    for _ in range(3):
        action, uncertainty = policy.act(obs, frame.points)
        assert action.shape == (SPEC.action_dim,) and np.all(np.isfinite(action))
        assert np.all(action >= SPEC.action_lower) and np.all(action <= SPEC.action_upper)
        assert uncertainty >= 0.0 and policy.validate(action, obs.arm_q) is None
    broken = action.copy()
    broken[0] = np.nan
    assert "non-finite" in str(policy.validate(broken))
