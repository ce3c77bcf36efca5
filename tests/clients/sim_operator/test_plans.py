import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.plans import LAYOUTS, MAX_LEVELLING_RAD, get_layout, levelling_turn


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


def test_objects_that_must_stand_are_stood_up_before_they_are_set_down() -> None:
    assert get_layout("stack").upright and get_layout("insertion").upright
    assert not get_layout("pick_place").upright  # anything resting in the box will do


@pytest.mark.parametrize("tilt_deg", [5.0, 20.0, 35.0, 59.0])
def test_the_levelling_turn_stands_a_tilted_object_up_and_keeps_its_yaw(tilt_deg: float) -> None:
    rng = np.random.default_rng(int(tilt_deg))
    yaw = Rotation.from_euler("z", rng.uniform(-np.pi, np.pi))
    tilt_axis = np.array([*rng.normal(size=2), 0.0])
    tilt = np.radians(tilt_deg) * tilt_axis / np.linalg.norm(tilt_axis)
    tilted = Rotation.from_rotvec(tilt) * yaw
    turn = levelling_turn(tilted.as_matrix())
    stood = turn @ tilted.as_matrix()
    assert stood[:, 2] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)
    assert turn @ turn.T == pytest.approx(np.eye(3), abs=1e-12) and np.linalg.det(turn) > 0
    # The smallest turn: by exactly the tilt, about a horizontal axis.
    assert np.degrees(Rotation.from_matrix(turn).magnitude()) == pytest.approx(tilt_deg)
    assert Rotation.from_matrix(turn).as_rotvec()[2] == pytest.approx(0.0, abs=1e-12)


def test_an_upright_or_fallen_object_is_not_turned() -> None:
    assert levelling_turn(Rotation.from_euler("z", 1.0).as_matrix()) == pytest.approx(np.eye(3))
    lying = Rotation.from_euler("x", MAX_LEVELLING_RAD + 0.1).as_matrix()
    assert levelling_turn(lying) == pytest.approx(np.eye(3))  # a person would regrasp it
    assert levelling_turn(Rotation.from_euler("x", np.pi).as_matrix()) == pytest.approx(np.eye(3))
