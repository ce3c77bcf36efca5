"""Each loss term of the task policy on hand-made batches, and their switches."""

from __future__ import annotations

from dataclasses import fields

import pytest
import torch

from policies.errors import PolicyConfigError
from policies.task.constants import TERMS
from policies.task.losses import (
    STILL_M,
    LossConfig,
    Targets,
    closure_term,
    direction_term,
    l1_term,
    l2_term,
    parts_term,
    per_sample_terms,
    weighted_total,
)
from policies.task.model import MemberOutput


def test_l1_and_l2_are_the_mean_absolute_and_squared_error_per_sample() -> None:
    prediction = torch.tensor([[[1.0, -1.0]], [[0.0, 0.0]]])
    target = torch.tensor([[[0.0, 1.0]], [[0.0, 0.0]]])
    assert torch.allclose(l1_term(prediction, target), torch.tensor([1.5, 0.0]))
    assert torch.allclose(l2_term(prediction, target), torch.tensor([2.5, 0.0]))


def test_direction_is_zero_when_aligned_two_when_opposed_and_ignores_still_steps() -> None:
    motion = torch.tensor([[[0.1, 0.0]], [[0.1, 0.0]], [[0.0, 0.1]]])
    predicted = torch.tensor([[[0.5, 0.0]], [[-0.1, 0.0]], [[0.1, 0.0]]])
    assert torch.allclose(direction_term(predicted, motion), torch.tensor([0.0, 2.0, 1.0]),
                          atol=1e-6)  # magnitude does not matter, only the angle
    still = torch.full((1, 1, 2), STILL_M / 10)
    assert direction_term(torch.tensor([[[-1.0, 0.0]]]), still).item() == 0.0


def test_closure_is_the_cross_entropy_of_the_closed_label() -> None:
    values = closure_term(torch.tensor([0.0, 20.0, -20.0]), torch.tensor([1.0, 1.0, 1.0]))
    assert values[0].item() == pytest.approx(0.6931, abs=1e-4)
    assert values[1].item() < 1e-6 and values[2].item() > 19.0


def _output(enhanced: bool) -> MemberOutput:
    chunk = torch.zeros(2, 1, 12)  # end-effector motion (6) and 6 hand targets
    parts = (torch.ones(2, 1, 6), torch.ones(2, 1, 6)) if enhanced else (None, None)
    return MemberOutput(chunk, torch.zeros(2), torch.zeros(2, 9), *parts)


def test_the_part_heads_are_trained_only_where_the_enhancement_has_them() -> None:
    chunk = torch.zeros(2, 1, 12)
    assert torch.equal(parts_term(_output(False), chunk), torch.zeros(2))
    assert torch.allclose(parts_term(_output(True), chunk), torch.full((2,), 4.0))


def test_switched_off_terms_are_not_computed_and_weights_add_up() -> None:
    targets = Targets(torch.ones(2, 1, 12), torch.full((2, 1, 3), 0.01), torch.ones(2),
                      torch.ones(2, 9))
    output = _output(True)
    motion = torch.full((2, 1, 3), 0.01)
    everything = per_sample_terms(output, targets, motion, LossConfig())
    assert set(everything) == set(TERMS) - {"dagger"}  # off unless given a weight
    config = LossConfig().without("direction", "aux_pose")
    terms = per_sample_terms(output, targets, motion, config)
    assert set(terms) == {"l1", "l2", "closure", "parts"}
    expected = (config.l1 * terms["l1"] + config.l2 * terms["l2"]
                + config.closure * terms["closure"] + config.parts * terms["parts"])
    assert torch.allclose(weighted_total(terms, config), expected)


def test_the_config_refuses_bad_weights_and_unknown_terms() -> None:
    assert tuple(f.name for f in fields(LossConfig)) == TERMS
    with pytest.raises(PolicyConfigError, match="must be >= 0"):
        LossConfig(l1=-1.0)
    with pytest.raises(PolicyConfigError, match="at least one"):
        LossConfig().without("l1", "l2", "direction")
    with pytest.raises(PolicyConfigError, match="unknown loss term"):
        LossConfig().without("l3")
