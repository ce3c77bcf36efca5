"""The grasp workflow's object list and dataset cache: synthesis objects widen the first and
key the second."""

from __future__ import annotations

import numpy as np
import pytest

from policies.grasp.pipeline import (
    dataset_path,
    held_out_objects,
    synthesis_object_ids,
    train_objects,
)
from policies.grasp.synthesis import SynthesisConfig, _synthesis_worker


def test_synthesis_runs_over_the_train_split_then_the_synthesis_objects() -> None:
    assert synthesis_object_ids(SynthesisConfig()) == train_objects()
    wider = synthesis_object_ids(SynthesisConfig(extra_objects_per_family=2))
    assert wider[:len(train_objects())] == train_objects()
    extra = wider[len(train_objects()):]
    assert len(extra) == 2 * 7 and all("_g0" in i for i in extra)
    assert not set(wider) & set(held_out_objects())  # never a held-out object


def test_a_wider_synthesis_is_cached_apart() -> None:
    plain = dataset_path(SynthesisConfig(), "xarm7_ability")
    assert plain.name == "grasps_pick_place_xarm7_ability_top100_p4_t24_s0.npz"  # as shipped
    assert dataset_path(SynthesisConfig(extra_objects_per_family=4), "xarm7_ability") != plain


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
