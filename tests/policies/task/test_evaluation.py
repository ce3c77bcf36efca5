"""Autonomous rollouts of a task policy in the simulator, and the statistics of its uncertainty
on failed against successful rollouts."""

from __future__ import annotations

import pytest

from policies.task.evaluation import Rollout, evaluate_policy, rollout, uncertainty_summary


def _rollout(success: bool, uncertainty: list[float]) -> Rollout:
    return Rollout(0, "cube", success, len(uncertainty), None if success else "timeout",
                   uncertainty)


def test_failures_that_were_more_uncertain_rank_above_successes() -> None:
    results = [_rollout(True, [0.1, 0.1, 0.2]), _rollout(True, [0.1, 0.3]),
               _rollout(False, [0.2, 0.5, 0.9]), _rollout(False, [0.4, 0.4])]
    summary = uncertainty_summary(results, window=1)
    assert summary["successes"] == summary["failures"] == 2
    assert summary["mean_failure_steps"] == pytest.approx(0.48)
    assert summary["mean_success_last_window"] == pytest.approx(0.25)  # 0.2 and 0.3
    assert summary["mean_failure_last_window"] == pytest.approx(0.65)
    assert summary["auroc_episode_mean"] == 1.0
    assert uncertainty_summary(results[:2])["auroc_episode_mean"] is None  # no failure
    assert _rollout(False, [0.2, 0.4]).as_dict()["uncertainty_max"] == 0.4


@pytest.mark.slow
def test_the_shipped_policy_runs_autonomously_on_two_seeds(workcell) -> None:
    from policies.task.policy import TaskPolicy

    policy = TaskPolicy.load()
    results = evaluate_policy(policy, [22000, 22001], max_steps=40)
    assert [r.seed for r in results] == [22000, 22001]
    for r in results:
        assert 1 <= r.steps <= 40 and len(r.uncertainty) == r.steps
        assert r.success or r.failure is not None
    # The same seed again gives the same rollout: nothing is left over from the last episode.
    cell = workcell("pick_place")
    again = rollout(cell, policy, 22000, max_steps=40)
    assert again.steps == results[0].steps
    assert again.uncertainty == pytest.approx(results[0].uncertainty, abs=1e-6)
