"""The ensemble's disagreement: zero when the members agree, growing with how far they part,
exposed by the policy on every step."""

from __future__ import annotations

from typing import cast

import numpy as np
import pytest
import torch

from policies.errors import PolicyInputError
from policies.task.policy import TaskPolicy
from policies.task.training import train_task_policy
from policies.task.uncertainty import disagreement
from tests.policies.task.small import SMALL
from tests.policies.task.tiny_data import observation_of, tiny_demonstrations


def test_disagreement_is_the_members_spread_in_standard_units() -> None:
    agree = np.ones((4, 3, 5))
    assert np.all(disagreement(agree) == 0.0)
    spread = agree.copy()
    spread[0] += 2.0  # one member off by 2 standard units on every joint
    assert disagreement(spread) == pytest.approx(np.full(3, np.std([2, 0, 0, 0], ddof=1)))
    assert np.all(disagreement(agree[:1]) == 0.0)  # one member cannot disagree
    with pytest.raises(PolicyInputError):
        disagreement(agree[0])


def test_the_policy_reports_more_uncertainty_where_its_members_part() -> None:
    demos = tiny_demonstrations(6)
    ensemble, _ = train_task_policy(demos, "pick_place", "xarm7_ability", SMALL)
    policy = TaskPolicy(ensemble, "test")
    frame = demos[0].frames[3]
    obs = observation_of(frame)
    policy.reset()
    action, trained = policy.act(obs, frame.points)
    assert action.shape == (13,) and trained > 0.0
    with torch.no_grad():  # push one member's action head away from the others
        head = cast(torch.nn.Module, ensemble.members[0].action_head)
        next(iter(head.parameters()))[:] += 0.5
    policy.reset()
    _, parted = policy.act(obs, frame.points)
    assert parted > 2 * trained
