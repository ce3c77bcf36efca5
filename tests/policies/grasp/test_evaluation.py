"""`evaluate_grasping` in the real simulator: what counts as a trial."""

import pytest

from policies.grasp.evaluation import evaluate_grasping
from policies.grasp.operator_pregrasp import OperatorPregraspModel


@pytest.fixture(scope="module")
def workcell():
    from sim.workcell import Workcell

    with Workcell("pick_place") as cell:
        yield cell


def test_an_unreachable_operator_pose_is_not_a_trial_per_object_either(workcell) -> None:
    # An operator 1.5 m from the object: arm IK never converges, so no shared trial is played.
    far = OperatorPregraspModel(backoff=(1.5, 1.6))
    result = evaluate_grasping(workcell, ["cylinder_00", "box_00"], "heuristic", "shared",
                               trials_per_object=2, operator_model=far)
    assert result.trials == 0
    assert result.per_object == {"cylinder_00": [0, 0], "box_00": [0, 0]}


@pytest.mark.slow
def test_per_object_trials_add_up_to_the_total(workcell) -> None:
    result = evaluate_grasping(workcell, ["cylinder_00", "box_00"], "heuristic", "autonomous",
                               trials_per_object=2)
    assert result.trials == sum(trials for _, trials in result.per_object.values()) == 4
    assert result.successes == sum(wins for wins, _ in result.per_object.values())


def test_shared_trials_from_the_over_operator_start_over_the_object(workcell) -> None:
    # The sessions' operator (open hand over the object, rest wrist) is reachable: trials play.
    result = evaluate_grasping(workcell, ["box_00"], "heuristic", "shared", trials_per_object=1,
                               operator_model=OperatorPregraspModel(style="over"))
    assert result.operator == "over" and result.trials == 1
