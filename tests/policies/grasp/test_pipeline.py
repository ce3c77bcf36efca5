"""The grasp workflow's object list and dataset cache: synthesis objects widen the first and
key the second."""

from __future__ import annotations

from policies.grasp.pipeline import (
    dataset_path,
    held_out_objects,
    synthesis_object_ids,
    train_objects,
)
from policies.grasp.synthesis import SynthesisConfig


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
