"""The assisted modes' habits: what a simulated person does with the grasp button."""

from __future__ import annotations

import pytest

from clients.sim_operator.assisted import PRESS_POINTS, AssistHabits
from clients.sim_operator.errors import SimOperatorError


def test_press_over_the_object_by_default() -> None:
    assert AssistHabits().press_at == "hover"
    assert set(PRESS_POINTS) == {"hover", "pregrasp"}


def test_an_unknown_press_point_is_refused_with_the_choices() -> None:
    with pytest.raises(SimOperatorError, match="hover, pregrasp"):
        AssistHabits(press_at="elbow")
