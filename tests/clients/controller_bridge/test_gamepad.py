"""Gamepad readings -> control frames (pygame's raw index order and the named mapping)."""

from __future__ import annotations

import pytest

from clients.controller_bridge.gamepad import GamepadMapping, GamepadState
from clients.controller_bridge.gamepad_layouts import XBOX
from protocol import IntentKind

REST_AXES = [0.0, 0.0, -1.0, 0.0, 0.0, -1.0]  # sticks centred, triggers released (SDL: -1)


def state_from_raw(axes: list[float], buttons: list[bool], hat: tuple[int, int]) -> GamepadState:
    named, held = XBOX.read(axes, buttons, [hat])
    return GamepadState(axes=named, buttons=held)


def test_raw_sdl_readings_become_named_state() -> None:
    axes = [0.5, -1.0, -1.0, 0.0, 0.25, 1.0]
    buttons = [True, False, False, False, True] + [False] * 6
    state = state_from_raw(axes, buttons, (-1, 0))
    assert state.axis("left_x") == 0.5 and state.axis("left_y") == -1.0
    assert state.axis("left_trigger") == 0.0 and state.axis("right_trigger") == 1.0
    assert state.buttons == {"a", "lb", "dpad_left"}


def test_sticks_map_to_base_velocities_with_a_dead_zone() -> None:
    mapping = GamepadMapping(max_linear=0.2, max_angular=1.0, dead_zone=0.1)
    # Left stick pushed fully away from the operator (SDL: -1) = forward; small jitter = 0.
    frame = mapping.frame_for(state_from_raw([0.05, -1.0, -1.0, -1.0, 0.0, -1.0], [], (0, 0)))
    assert frame.linear == pytest.approx((0.2, 0.0, 0.0))
    assert frame.angular == pytest.approx((0.0, 0.0, 1.0))  # right stick left = yaw left (+z)
    assert frame.trigger == 0.0
    resting = mapping.frame_for(state_from_raw(REST_AXES, [], (0, 0)))
    assert not resting.commands_motion


def test_shoulder_buttons_move_vertically_and_trigger_closes() -> None:
    mapping = GamepadMapping(max_linear=0.1)
    frame = mapping.frame_for(GamepadState(axes={"right_trigger": 0.5},
                                           buttons=frozenset({"rb"})))
    assert frame.linear == pytest.approx((0.0, 0.0, 0.1))
    assert 0.45 < frame.trigger < 0.5  # type: ignore[operator]


def test_intents_fire_once_per_press() -> None:
    mapping = GamepadMapping()
    pressed = GamepadState(buttons=frozenset({"a", "b"}))
    assert set(mapping.frame_for(pressed).intents) == {IntentKind.REQUEST_GRASP,
                                                       IntentKind.TAKE_OVER}
    assert mapping.frame_for(pressed).intents == ()  # still held: no repeat
    mapping.frame_for(GamepadState())
    assert mapping.frame_for(GamepadState(buttons=frozenset({"x"}))).intents == (
        IntentKind.HAND_BACK,)
