"""The tactile test: its plan, its conditions over the same trials, and its refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from policies.errors import CheckpointError, PolicyConfigError
from policies.hand.evaluation import condition_policy, run_tactile_test, tactile_plan
from policies.hand.force_controller import ForceControllerConfig
from policies.hand.trial import without_forces
from sim.objects.catalog import objects_in_split


def test_the_plan_walks_the_split_round_robin_with_consecutive_seeds() -> None:
    held_out = [o.object_id for o in objects_in_split("held_out")]
    plan = tactile_plan("held_out", len(held_out) + 2, 5000)
    assert [o for o, _ in plan] == held_out + held_out[:2]
    assert [s for _, s in plan] == list(range(5000, 5000 + len(held_out) + 2))
    with pytest.raises(PolicyConfigError):
        tactile_plan("held_out", 0, 5000)


def test_conditions_pick_their_policy_and_what_they_zero() -> None:
    config = ForceControllerConfig()
    policy, zero = condition_policy("no-force", "xarm7_ability", config, None)
    assert policy.name == "force-controller" and zero is without_forces
    policy, zero = condition_policy("resultant-force", "xarm7_ability", config, None)
    assert policy.name == "force-controller" and zero is None
    with pytest.raises(PolicyConfigError, match="unknown condition"):
        condition_policy("vision", "xarm7_ability", config, None)


def test_a_missing_checkpoint_fails_before_any_trial(tmp_path: Path) -> None:
    missing = tmp_path / "hand.pt"
    with pytest.raises(CheckpointError, match="tandem train hand"):
        run_tactile_test([("box_03", 1)], ("resultant-force", "learned"), checkpoint=missing)


@pytest.mark.slow
def test_every_condition_runs_the_same_trials_and_reports_them() -> None:
    plan = tactile_plan("train", 2, 1000)
    results = run_tactile_test(plan, ("no-force", "resultant-force"))
    assert [r.condition for r in results] == ["no-force", "resultant-force"]
    for result in results:
        assert [(t.object_id, t.seed) for t in result.trials] == plan
        assert 0 <= result.successes <= result.grasped <= len(plan)
        assert all(t.failure is None for t in result.trials)
        summary = result.as_dict()
        assert summary["trials"] == 2 and len(summary["per_trial"]) == 2  # type: ignore[arg-type]
    # Zeroed forces: the policy saw no grip at all.
    assert all(t.mean_grip_force == 0.0 for t in results[0].trials)
