import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.plans import LAYOUTS, get_layout


def test_every_task_names_its_goal_and_finds_the_target() -> None:
    assert set(LAYOUTS) == {"pick_place", "stack", "insertion"}
    assert get_layout("pick_place").target_name(["cylinder_00", "box"]) == "cylinder_00"
    assert get_layout("stack").target_name(["cube", "hex_prism_01"]) == "hex_prism_01"
    with pytest.raises(SimOperatorError):
        get_layout("insertion").target_name(["can", "box"])  # no container shown
    with pytest.raises(SimOperatorError):
        get_layout("pick_place").target_name(["a", "b", "box"])  # which one?
    with pytest.raises(SimOperatorError):
        get_layout("juggle")


def test_goal_surfaces() -> None:
    # The cube rests on the table: its top is twice its centre height; a box's origin is its floor.
    assert get_layout("stack").surface_z(np.array([0.4, 0.1, 0.03])) == pytest.approx(0.06)
    assert get_layout("pick_place").surface_z(np.array([0.4, 0.1, 0.01])) == pytest.approx(0.01)
