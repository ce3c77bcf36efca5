"""The three weightings' sampling mass, the epoch sampler that draws by them, and its shards."""

from __future__ import annotations

import numpy as np
import pytest

from policies.distributed import Parallel
from policies.errors import PolicyConfigError
from policies.task.training import epoch_sampler
from policies.task.weighting import (
    SIRIUS_PRE_INTERVENTION,
    StepClass,
    mass_by_class,
    sampling_weights,
    step_class,
)

# 60 demonstration, 30 autonomous, 10 corrective and 5 pre-intervention steps
CLASSES = np.array([StepClass.DEMO] * 60 + [StepClass.ROBOT] * 30
                   + [StepClass.INTERVENTION] * 10 + [StepClass.PRE_INTERVENTION] * 5, np.int8)


def test_steps_are_classed_by_source_and_window() -> None:
    assert step_class("human:correction", False, "autonomy") is StepClass.INTERVENTION
    assert step_class("human:correction", True, "autonomy") is StepClass.INTERVENTION
    assert step_class("policy:task", False, "autonomy") is StepClass.ROBOT
    assert step_class("policy:task", True, "autonomy") is StepClass.PRE_INTERVENTION
    assert step_class("human", False, "teleop") is StepClass.DEMO
    assert step_class("policy:grasp", False, "assist-manual") is StepClass.DEMO
    # in autonomy the grasp policy only ever runs for a correction that asked for it
    assert step_class("policy:grasp", False, "autonomy") is StepClass.INTERVENTION


def test_iwr_gives_the_corrections_half_the_mass() -> None:
    weights = sampling_weights(CLASSES, "iwr")
    assert weights.sum() == pytest.approx(1.0)
    mass = mass_by_class(weights, CLASSES)
    assert mass["intervention"] == pytest.approx(0.5)
    # the other half shared equally per step among the 95 other steps
    assert mass["demo"] == pytest.approx(0.5 * 60 / 95)
    assert mass["pre_intervention"] == pytest.approx(0.5 * 5 / 95)
    assert len(set(np.round(weights[CLASSES != StepClass.INTERVENTION], 12))) == 1


def test_sirius_down_weights_the_pre_intervention_steps() -> None:
    weights = sampling_weights(CLASSES, "sirius")
    mass = mass_by_class(weights, CLASSES)
    assert mass["intervention"] == pytest.approx(0.5)
    robot = weights[CLASSES == StepClass.ROBOT][0]
    pre = weights[CLASSES == StepClass.PRE_INTERVENTION][0]
    assert pre == pytest.approx(SIRIUS_PRE_INTERVENTION * robot)
    assert weights[CLASSES == StepClass.DEMO][0] == pytest.approx(robot)
    assert mass["demo"] + mass["robot"] + mass["pre_intervention"] == pytest.approx(0.5)


def test_uniform_weighs_every_step_alike_and_iwr_needs_corrections_to_differ() -> None:
    assert np.allclose(sampling_weights(CLASSES, "uniform"), 1 / len(CLASSES))
    no_corrections = CLASSES[CLASSES != StepClass.INTERVENTION]
    assert np.allclose(sampling_weights(no_corrections, "iwr"), 1 / len(no_corrections))
    only = np.full(4, StepClass.INTERVENTION, np.int8)
    assert np.allclose(sampling_weights(only, "iwr"), 0.25)
    with pytest.raises(PolicyConfigError, match="unknown weighting"):
        sampling_weights(CLASSES, "dagger")  # type: ignore[arg-type]


def test_the_epoch_sampler_draws_by_the_weights() -> None:
    weights = sampling_weights(CLASSES, "iwr")
    sampler = epoch_sampler(len(CLASSES), weights, 32, seed=0, parallel=Parallel())
    assert sampler is not None
    drawn = np.concatenate([batch for epoch in range(200) for batch in sampler(epoch)])
    share = np.mean(CLASSES[drawn] == StepClass.INTERVENTION)
    assert share == pytest.approx(0.5, abs=0.02)  # 10 of 105 steps, drawn half the time
    assert epoch_sampler(len(CLASSES), None, 32, 0, Parallel()) is None  # the loop's shuffle


def test_two_processes_split_every_global_batch_between_them() -> None:
    weights = sampling_weights(CLASSES, "iwr")
    ranks = [epoch_sampler(len(CLASSES), weights, 32, 0, Parallel(rank, 2, rank, "gloo"))
             for rank in (0, 1)]
    alone = epoch_sampler(len(CLASSES), weights, 32, 0, Parallel())
    assert all(r is not None for r in ranks) and alone is not None
    for first, second, whole in zip(ranks[0](3), ranks[1](3), alone(3), strict=True):  # type: ignore[misc]
        assert len(first) == len(second) >= 1
        padded = np.concatenate([whole, whole[: (-len(whole)) % 2]])
        assert sorted(np.concatenate([first, second])) == sorted(padded)
