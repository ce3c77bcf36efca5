"""The assisted modes' habits: what a simulated person does with the grasp button."""

from __future__ import annotations

import numpy as np
import pytest

from clients.sim_operator.assisted import (
    HOLD_POINTS,
    PRESS_POINTS,
    REACH_PRESHAPE_CLOSURE,
    AssistHabits,
    reach_preshape,
)
from clients.sim_operator.errors import SimOperatorError


def test_press_over_the_object_by_default() -> None:
    assert AssistHabits().press_at == "hover"
    assert set(PRESS_POINTS) == {"hover", "pregrasp", "object"}


def test_an_unknown_press_point_is_refused_with_the_choices() -> None:
    with pytest.raises(SimOperatorError, match="hover, pregrasp, object"):
        AssistHabits(press_at="elbow")


def test_the_switcher_is_waited_for_over_the_object_unless_told_otherwise() -> None:
    assert AssistHabits().neural_hold_at == "object"
    assert AssistHabits(neural_hold_at="hover").neural_hold_at == "hover"
    assert AssistHabits(neural_hold_at="pregrasp").neural_hold_at == "pregrasp"
    with pytest.raises(SimOperatorError, match="pregrasp, hover, object"):
        AssistHabits(neural_hold_at="elbow")
    assert set(HOLD_POINTS) == {"pregrasp", "hover", "object"}


def test_the_press_comes_on_sight_unless_a_lead_is_given() -> None:
    assert AssistHabits().press_lead_s == 0.0
    assert AssistHabits(press_lead_s=0.3).press_lead_s == 0.3
    with pytest.raises(SimOperatorError, match="press_lead_s"):
        AssistHabits(press_lead_s=-0.1)


def test_the_hover_over_the_object_needs_a_clearance_of_zero_or_more() -> None:
    assert AssistHabits(press_at="object", hover_clearance_m=0.0).hover_clearance_m == 0.0
    with pytest.raises(SimOperatorError, match="clearance"):
        AssistHabits(hover_clearance_m=-0.01)


def test_the_hand_formed_on_the_way_in_is_wider_for_a_larger_object() -> None:
    from clients.sim_operator.grasp import get_strategy

    strategy = get_strategy("xarm7_ability")
    rng = np.random.default_rng(0)

    def closure(half_height: float) -> float:
        return float(np.mean([reach_preshape(strategy, half_height, rng)[0] for _ in range(200)]))

    small, medium, large = closure(0.015), closure(0.04), closure(0.08)
    assert small > medium > large  # a larger object: a wider aperture, fingers less curled
    assert small == pytest.approx(REACH_PRESHAPE_CLOSURE[1], abs=0.01)
    assert large == pytest.approx(REACH_PRESHAPE_CLOSURE[0], abs=0.01)
    # The thumb stays opposed as in the strategy's own pre-shape; a size never seen is medium.
    assert reach_preshape(strategy, 0.04, rng)[1] == strategy.hand_preshape[1]
    assert 0.3 < reach_preshape(strategy, None, rng)[0] < 0.5


def test_the_preshape_lead_is_a_share_of_the_reach() -> None:
    assert AssistHabits().preshape_on_reach is False  # the earlier recordings' habit
    assert AssistHabits(preshape_on_reach=True, preshape_lead=0.0).preshape_lead == 0.0
    for lead in (-0.1, 1.0):
        with pytest.raises(SimOperatorError, match="preshape_lead"):
            AssistHabits(preshape_lead=lead)
