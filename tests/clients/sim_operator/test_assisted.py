"""The assisted modes' habits: what a simulated person does with the grasp button."""

from __future__ import annotations

import pytest

from clients.sim_operator.assisted import PRESS_POINTS, AssistHabits
from clients.sim_operator.errors import SimOperatorError


def test_press_over_the_object_by_default() -> None:
    assert AssistHabits().press_at == "hover"
    assert set(PRESS_POINTS) == {"hover", "pregrasp", "object"}


def test_an_unknown_press_point_is_refused_with_the_choices() -> None:
    with pytest.raises(SimOperatorError, match="hover, pregrasp, object"):
        AssistHabits(press_at="elbow")


def test_the_hover_over_the_object_needs_a_clearance_of_zero_or_more() -> None:
    assert AssistHabits(press_at="object", hover_clearance_m=0.0).hover_clearance_m == 0.0
    with pytest.raises(SimOperatorError, match="clearance"):
        AssistHabits(hover_clearance_m=-0.01)
