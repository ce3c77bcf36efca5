"""Terminal key presses -> control frames (no terminal needed: the mapping is pure)."""

from __future__ import annotations

import math

import pytest

from clients.controller_bridge.keyboard import KeyboardMapping, split_keys
from protocol import IntentKind


def test_escape_sequences_and_characters_split_into_key_names() -> None:
    assert split_keys("w\x1b[Aa\x1b[6~\x1bq\x03") == [
        "w", "up", "a", "page_down", "escape", "q", "ctrl_c"]


@pytest.mark.parametrize(("key", "axis", "sign"), [
    ("w", 0, 1), ("up", 0, 1), ("s", 0, -1), ("a", 1, 1), ("d", 1, -1), ("right", 1, -1),
    ("r", 2, 1), ("f", 2, -1), ("page_up", 2, 1), ("W", 0, 1),
])
def test_movement_keys_step_along_base_axes(key: str, axis: int, sign: int) -> None:
    frame = KeyboardMapping(step_m=0.02).frame_for(key)
    assert frame is not None
    expected = [0.0, 0.0, 0.0]
    expected[axis] = sign * 0.02
    assert list(frame.step_linear) == expected
    assert frame.step_angular == (0.0, 0.0, 0.0) and frame.commands_motion


def test_rotation_keys_turn_about_base_axes() -> None:
    mapping = KeyboardMapping(step_rad=math.radians(10))
    yaw_left = mapping.frame_for("j")
    assert yaw_left is not None
    assert yaw_left.step_angular == pytest.approx((0.0, 0.0, math.radians(10)))
    roll = mapping.frame_for("o")
    assert roll is not None and roll.step_angular[0] > 0


def test_hand_keys_and_intents() -> None:
    mapping = KeyboardMapping(trigger_step=0.25)
    frame = mapping.frame_for_keys(["c", "c", "v"])
    assert frame.trigger_step == pytest.approx(0.25) and frame.trigger is None
    assert mapping.frame_for("x").trigger == 1.0  # type: ignore[union-attr]
    assert mapping.frame_for("x").trigger == 0.0  # type: ignore[union-attr]
    merged = mapping.frame_for_keys(["g", "w", "t", "b", "z"])  # z is unbound
    assert merged.intents == (IntentKind.REQUEST_GRASP, IntentKind.TAKE_OVER,
                              IntentKind.HAND_BACK)
    assert merged.step_linear[0] == pytest.approx(0.01) and not merged.quit
    assert mapping.frame_for_keys(["w", "q"]).quit
    assert mapping.frame_for("z") is None


def test_several_presses_in_one_tick_add_up() -> None:
    frame = KeyboardMapping(step_m=0.01).frame_for_keys(["w"] * 3 + ["a"])
    assert frame.step_linear == pytest.approx((0.03, 0.01, 0.0))
