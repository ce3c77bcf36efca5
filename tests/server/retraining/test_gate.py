"""The gate's rule on paired per-seed outcomes: at least as good (within the margin) promotes,
a regression does not, and both sides' figures are kept either way."""

from __future__ import annotations

import pytest

from server.retraining.gate import decide


def outcomes(successes: list[int]) -> list[dict]:
    return [{"seed": 23000 + i, "success": bool(s), "failure": None if s else "timeout",
             "steps": 100} for i, s in enumerate(successes)]


def test_at_least_as_good_promotes_and_a_regression_does_not() -> None:
    better = decide("task_pick_place@2", outcomes([1, 1, 0, 1]), "task_pick_place@1",
                    outcomes([1, 0, 0, 1]), margin=0.0)
    assert better.promote and better.figures["only_candidate"] == 1
    tie = decide("a@2", outcomes([0, 1]), "a@1", outcomes([1, 0]), margin=0.0)
    assert tie.promote  # the same rate on the same seeds: at least as good

    worse = decide("task_pick_place@3", outcomes([1, 0, 0, 0]), "task_pick_place@2",
                   outcomes([1, 1, 0, 1]), margin=0.0)
    assert not worse.promote and "a regression" in worse.reason
    figures = worse.figures
    assert figures["candidate"]["success_rate"] == 0.25
    assert figures["incumbent"]["success_rate"] == 0.75
    assert [s["success"] for s in figures["incumbent"]["per_seed"]] == [True, True, False, True]
    assert figures["only_incumbent"] == 2 and figures["seeds"] == [23000, 23001, 23002, 23003]


def test_the_margin_allows_a_small_drop() -> None:
    assert decide("a@2", outcomes([1, 1, 1, 0]), "a@1", outcomes([1, 1, 1, 1]),
                  margin=0.25).promote
    assert not decide("a@2", outcomes([1, 1, 0, 0]), "a@1", outcomes([1, 1, 1, 1]),
                      margin=0.25).promote


@pytest.mark.slow  # a workcell and four episodes (~40 s)
def test_the_gate_runs_both_sides_with_the_grasp_hand_over_when_given_a_grasp_policy() -> None:
    from policies.grasp.checkpoint import default_grasp_path
    from policies.task.checkpoint import default_task_path
    from server.retraining.gate import run_gate

    task = default_task_path("pick_place")
    # Tuning seed 21013 (cylinder_00): the shipped task policy alone closes beside the
    # cylinder until time runs out; handing its grasp over, it succeeds (docs/benchmarks.md).
    common = dict(task="pick_place", robot="xarm7_ability", seeds=[21013], margin=0.0,
                  max_steps=600)
    plain = run_gate(task, "a@2", task, "a@1", **common)  # type: ignore[arg-type]
    handed = run_gate(task, "a@2", task, "a@1", grasp_path=default_grasp_path(),
                      grasp_label="grasp@7", **common)  # type: ignore[arg-type]
    assert plain.figures["grasp_handoff"] is None and "grasps handed" not in plain.reason
    assert handed.figures["grasp_handoff"] == "grasp@7"
    assert handed.reason.endswith("grasps handed to grasp@7")
    assert [plain.figures[side]["successes"] for side in ("candidate", "incumbent")] == [0, 0]
    assert [handed.figures[side]["successes"] for side in ("candidate", "incumbent")] == [1, 1]


def test_a_comparison_on_other_seeds_is_refused() -> None:
    with pytest.raises(ValueError, match="same non-empty seeds"):
        decide("a@2", outcomes([1]), "a@1", outcomes([1, 0]), margin=0.0)
