"""SpaceMouse cap readings -> control frames, and the rest-bias calibration."""

from __future__ import annotations

import numpy as np
import pytest

from clients.controller_bridge.errors import CalibrationError
from clients.controller_bridge.spacemouse import (
    DEVICE_TO_BASE,
    FULL_SCALE,
    SpaceMouseMapping,
    SpaceMouseState,
    is_spacemouse,
    measure_rest_bias,
)
from protocol import IntentKind


def test_device_axes_map_to_a_proper_rotation_of_base_axes() -> None:
    assert np.linalg.det(DEVICE_TO_BASE) == pytest.approx(1.0)
    mapping = SpaceMouseMapping(max_linear=0.2, max_angular=1.0, dead_zone=0.0)
    # Cap pushed away from the operator (device -Y) = forward (+x); pressed down (+Z) = down.
    frame = mapping.frame_for(SpaceMouseState(raw=(0, -FULL_SCALE, FULL_SCALE / 2, 0, 0, 0)))
    assert frame.linear == pytest.approx((0.2, 0.0, -0.1))
    twist = mapping.frame_for(SpaceMouseState(raw=(0, 0, 0, 0, 0, -FULL_SCALE)))
    assert twist.angular == pytest.approx((0.0, 0.0, 1.0))  # twisted counter-clockwise: yaw left


def test_bias_and_signs_from_the_calibration_are_applied() -> None:
    mapping = SpaceMouseMapping.from_offsets({"bias": [10, 0, 0, 0, 0, 0],
                                              "axis_signs": [-1, 1, 1, 1, 1, 1]})
    mapping.dead_zone = 0.05
    assert not mapping.frame_for(SpaceMouseState(raw=(10, 0, 0, 0, 0, 0))).commands_motion
    frame = mapping.frame_for(SpaceMouseState(raw=(10 + FULL_SCALE, 0, 0, 0, 0, 0)))
    assert frame.linear[1] == pytest.approx(mapping.max_linear)  # flipped X: +X now reads left
    with pytest.raises(CalibrationError):
        SpaceMouseMapping.from_offsets({"bias": [1, 2]})


def test_buttons_toggle_the_hand_and_request_a_grasp() -> None:
    mapping = SpaceMouseMapping()
    assert mapping.frame_for(SpaceMouseState(buttons=frozenset({"left"}))).trigger == 1.0
    assert mapping.frame_for(SpaceMouseState(buttons=frozenset({"left"}))).trigger is None
    assert mapping.frame_for(SpaceMouseState()).trigger is None
    assert mapping.frame_for(SpaceMouseState(buttons=frozenset({"left"}))).trigger == 0.0
    assert mapping.frame_for(SpaceMouseState(buttons=frozenset({"right"}))).intents == (
        IntentKind.REQUEST_GRASP,)


def test_rest_bias_is_the_median_and_refuses_a_touched_cap() -> None:
    rng = np.random.default_rng(0)
    readings = np.array([4, -3, 2, 0, 1, 0]) + rng.integers(-2, 3, size=(40, 6))
    assert measure_rest_bias(readings.tolist()) == pytest.approx([4, -3, 2, 0, 1, 0], abs=2)
    readings[5, 1] = 300
    with pytest.raises(CalibrationError, match="moved"):
        measure_rest_bias(readings.tolist())
    with pytest.raises(CalibrationError):
        measure_rest_bias([[0] * 6] * 2)


def test_device_names_are_recognised() -> None:
    assert is_spacemouse("3Dconnexion SpaceMouse Compact")
    assert is_spacemouse("3Dconnexion SpaceNavigator")
    assert not is_spacemouse("Logitech USB Receiver")
