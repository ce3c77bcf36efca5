"""A task policy whose network outputs NaN proposes a non-finite action that `validate`
refuses (the step holds; autonomy hands over as policy_invalid); nothing raises."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from policies.checkpoints import load_checkpoint, save_checkpoint
from policies.task.arm_space import MOTION_DIM, mean_pose
from policies.task.checkpoint import default_task_path
from policies.task.evaluation import rollout
from policies.task.policy import TaskPolicy
from sim.workcell import Workcell


def test_the_mean_of_a_non_finite_pose_is_non_finite() -> None:
    poses = np.stack([np.eye(4), np.full((4, 4), np.nan)])
    assert np.isnan(mean_pose(poses, np.array([1.0, 1.0]))).all()


@pytest.mark.parametrize("output", [0, MOTION_DIM])  # the arm's motion, the hand's target
def test_a_nan_network_is_refused_not_raised(tmp_path: Path, output: int) -> None:
    checkpoint = load_checkpoint(default_task_path("pick_place"), "task")
    state = {k: v.clone() for k, v in checkpoint.state_dict.items()}
    state["output_mean"][output] = float("nan")
    path = tmp_path / "task_pick_place_nan.pt"
    save_checkpoint(path, replace(checkpoint, state_dict=state))
    policy = TaskPolicy.load(path)
    with Workcell("pick_place", policy.robot) as workcell:
        result = rollout(workcell, policy, seed=21000, max_steps=20)
    assert result.failure is not None and result.failure.startswith("policy_invalid"), result
