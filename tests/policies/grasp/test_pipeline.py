"""The grasp workflow's object list and dataset cache: synthesis objects widen the first and
key the second."""

from __future__ import annotations

import numpy as np
import pytest

from policies.grasp.executor import ExecutorConfig
from policies.grasp.pipeline import (
    dataset_path,
    held_out_objects,
    plan_digest,
    synthesis_object_ids,
    train_objects,
)
from policies.grasp.synthesis import LIFT_TEST_PLAN, SynthesisConfig, _synthesis_worker


def test_synthesis_runs_over_the_train_split_then_the_synthesis_objects() -> None:
    assert synthesis_object_ids(SynthesisConfig(extra_objects_per_family=0)) == train_objects()
    assert len(synthesis_object_ids(SynthesisConfig())) == 21 + 4 * 7  # as shipped
    wider = synthesis_object_ids(SynthesisConfig(extra_objects_per_family=2))
    assert wider[:len(train_objects())] == train_objects()
    extra = wider[len(train_objects()):]
    assert len(extra) == 2 * 7 and all("_g0" in i for i in extra)
    assert not set(wider) & set(held_out_objects())  # never a held-out object


def test_a_wider_synthesis_or_another_plan_is_cached_apart() -> None:
    shipped = dataset_path(SynthesisConfig(), "xarm7_ability")
    assert shipped.name == (
        f"grasps_pick_place_xarm7_ability_top100_p4_t24_x4_e{plan_digest(SynthesisConfig())}_s0.npz"
    )
    narrow = dataset_path(SynthesisConfig(extra_objects_per_family=0), "xarm7_ability")
    assert narrow.name == shipped.name.replace("_x4", "")
    session_plan = SynthesisConfig(executor=ExecutorConfig())
    assert plan_digest(session_plan) != plan_digest(SynthesisConfig())
    assert dataset_path(session_plan, "xarm7_ability") != shipped
    assert plan_digest(SynthesisConfig(executor=LIFT_TEST_PLAN)) == plan_digest(SynthesisConfig())


def test_the_lift_tests_run_the_longer_plan_and_sessions_the_shorter() -> None:
    session = ExecutorConfig()
    assert SynthesisConfig().executor == LIFT_TEST_PLAN != session
    assert LIFT_TEST_PLAN.close_steps > session.close_steps
    assert LIFT_TEST_PLAN.lift_steps > session.lift_steps
    assert "approach" in LIFT_TEST_PLAN.arrival_phases and session.arrival_phases == ("transit",)


@pytest.mark.slow
def test_a_synthesis_worker_lift_tests_a_synthesis_object_and_reports_on_stderr(capsys) -> None:
    """The worker `tandem train grasp` spawns, in-process: real lift tests of a synthesis
    object, and its progress kept off stdout, where `--json` prints the summary."""
    config = SynthesisConfig(placements_per_object=1, trials_per_placement=2, seed=3)
    dataset = _synthesis_worker(("pick_place", "xarm7_ability", ["cylinder_g00"], config))
    report = dataset.metadata["synthesis"]
    assert report["objects"] == ["cylinder_g00"] and report["samples"] == 2
    assert len(dataset) == report["lift_tests"] == report["tests_per_object"]["cylinder_g00"]
    assert set(dataset.object_ids.tolist()) <= {"cylinder_g00"}
    assert np.isfinite(dataset.points).all() and dataset.points.shape[1] == config.n_points
    out, err = capsys.readouterr()
    assert out == "" and "[synthesis] 1/1 cylinder_g00" in err
