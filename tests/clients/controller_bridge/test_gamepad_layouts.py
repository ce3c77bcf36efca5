"""Gamepad layouts for Xbox, PlayStation and Switch Pro pads, from SDL's mapping database or the
pad's USB vendor / name, overridable by the calibration; checked on recorded device data."""

from __future__ import annotations

from typing import Any

import pytest

from clients.controller_bridge.errors import CalibrationError
from clients.controller_bridge.gamepad import GamepadMapping, GamepadState
from clients.controller_bridge.gamepad_layouts import (
    PLAYSTATION,
    SWITCH_PRO,
    XBOX,
    GamepadLayout,
    Source,
    guid_usb_ids,
    layout_from_sdl,
    pad_family,
    parse_sdl_mapping_line,
    pick_layout,
)
from protocol import IntentKind

# Recorded: entries of SDL 2.28.4's mapping database as compiled into the libSDL2 that pygame
# 2.6.1's Linux wheel ships (read out of the binary). GUID, name, where each control sits.
SDL_PS4 = ("030000004c050000c405000011810000,PS4 Controller,a:b0,b:b1,back:b8,dpdown:h0.4,"
           "dpleft:h0.8,dpright:h0.2,dpup:h0.1,guide:b10,leftshoulder:b4,leftstick:b11,"
           "lefttrigger:a2,leftx:a0,lefty:a1,rightshoulder:b5,rightstick:b12,righttrigger:a5,"
           "rightx:a3,righty:a4,start:b9,x:b3,y:b2,")
SDL_SWITCH_PRO = ("050000007e0500000920000001800000,Nintendo Switch Pro Controller,a:b1,b:b0,"
                  "back:b9,dpdown:h0.4,dpleft:h0.8,dpright:h0.2,dpup:h0.1,guide:b11,"
                  "leftshoulder:b5,leftstick:b12,lefttrigger:b7,leftx:a0,lefty:a1,"
                  "rightshoulder:b6,rightstick:b13,righttrigger:b8,rightx:a2,righty:a3,"
                  "start:b10,x:b2,y:b3,hint:SDL_GAMECONTROLLER_USE_BUTTON_LABELS:=1,")
SDL_XBOX_360 = ("030000005e0400008e02000010010000,X360 Controller,a:b0,b:b1,back:b6,"
                "dpdown:h0.4,dpleft:h0.8,dpright:h0.2,dpup:h0.1,guide:b8,leftshoulder:b4,"
                "leftstick:b9,lefttrigger:a2,leftx:a0,lefty:a1,rightshoulder:b5,rightstick:b10,"
                "righttrigger:a5,rightx:a3,righty:a4,start:b7,x:b2,y:b3,")
SDL_NES30 = ("030000003512000012ab000010010000,8BitDo NES30 Gamepad,a:b0,b:b1,back:b10,"
             "dpdown:+a1,dpleft:-a0,dpright:+a0,dpup:-a1,leftshoulder:b6,rightshoulder:b7,"
             "start:b11,x:b3,y:b4,")
# Readings as pygame reports them on Linux (sticks centred, whole-axis triggers at -1).
PS4_REST_AXES = [0.0, 0.0, -1.0, 0.0, 0.0, -1.0]
SWITCH_REST_AXES = [0.0, 0.0, 0.0, 0.0]


def _buttons(count: int, *held: int) -> list[bool]:
    return [i in held for i in range(count)]


@pytest.mark.parametrize(("line", "built_in"), [(SDL_PS4, PLAYSTATION),
                                                (SDL_SWITCH_PRO, SWITCH_PRO),
                                                (SDL_XBOX_360, XBOX)])
def test_the_built_in_layouts_agree_with_sdls_database(line: str,
                                                       built_in: GamepadLayout) -> None:
    guid, name, mapping = parse_sdl_mapping_line(line)
    from_sdl = layout_from_sdl(mapping, name)
    assert dict(from_sdl.controls) == dict(built_in.controls)
    assert pick_layout(name, guid).controls == built_in.controls  # the same without SDL's help


def test_a_playstation_pads_r2_closes_the_hand_instead_of_ending_the_episode() -> None:
    guid, name, _ = parse_sdl_mapping_line(SDL_PS4)
    layout = pick_layout(name, guid)
    assert layout.name == "playstation" and "054c" in layout.origin
    # R2 half pressed: axis 5 at 0.0 and its digital twin, button 7 (hid-playstation reports
    # both). Read with an Xbox layout, button 7 is Start: end_episode.
    axes = PS4_REST_AXES[:5] + [0.0]
    mapping = GamepadMapping()
    frame = mapping.frame_for(GamepadState(*layout.read(axes, _buttons(13, 7), [(0, 0)])))
    assert frame.trigger == pytest.approx(0.49, abs=0.02) and frame.intents == ()
    xbox = GamepadMapping().frame_for(GamepadState(*XBOX.read(axes, _buttons(13, 7), [(0, 0)])))
    assert xbox.intents == (IntentKind.END_EPISODE,)  # what the fixed layout did
    # Cross asks for a grasp; Share (button 8) is Back: reset.
    assert mapping.frame_for(GamepadState(*layout.read(PS4_REST_AXES, _buttons(13, 0),
                                                       [(0, 0)]))).intents == (
        IntentKind.REQUEST_GRASP,)
    assert mapping.frame_for(GamepadState(*layout.read(PS4_REST_AXES, _buttons(13, 8),
                                                       [(0, 0)]))).intents == (IntentKind.RESET,)


def test_a_switch_pro_pad_has_its_right_stick_on_axes_2_and_3_and_digital_triggers() -> None:
    guid, name, _ = parse_sdl_mapping_line(SDL_SWITCH_PRO)
    layout = pick_layout(name, guid)
    assert layout.name == "switch_pro"
    mapping = GamepadMapping(dead_zone=0.1, max_angular=1.0)
    # Right stick pushed left (axis 2 = -1) and ZR held (button 8).
    frame = mapping.frame_for(GamepadState(*layout.read([0.0, 0.0, -1.0, 0.0],
                                                        _buttons(16, 8), [(0, 0)])))
    assert frame.angular == pytest.approx((0.0, 0.0, 1.0)) and frame.trigger == 1.0
    assert not frame.linear[0] and not frame.linear[1]
    # The button printed A (button 1) asks for a grasp, as SDL reads Nintendo labels.
    assert mapping.frame_for(GamepadState(*layout.read(SWITCH_REST_AXES, _buttons(16, 1),
                                                       [(0, 0)]))).intents == (
        IntentKind.REQUEST_GRASP,)


def test_sdls_mapping_is_preferred_and_half_axes_read() -> None:
    guid, name, mapping = parse_sdl_mapping_line(SDL_NES30)
    layout = pick_layout(name, guid, mapping)
    assert layout.origin == "SDL mapping database"
    _, held = layout.read([1.0, -1.0], _buttons(12), [])  # d-pad right and up, as axes
    assert held == {"dpad_right", "dpad_up"}
    assert "left_x" not in layout.controls  # no stick on this pad: no motion from nothing


def test_families_by_usb_vendor_then_by_name() -> None:
    assert guid_usb_ids("030000004c050000c405000011810000") == (0x054C, 0x05C4)
    assert guid_usb_ids("78696e70757401000000000000000000") is None  # Windows "xinput" GUID
    assert guid_usb_ids("not hex") is None
    assert pad_family("whatever", "050000007e0500000920000001800000") == "switch_pro"
    assert pad_family("Xbox Wireless Controller") == "xbox"
    assert pad_family("Sony Interactive Entertainment DualSense Wireless Controller") == \
        "playstation"
    assert pad_family("Generic USB Joystick") is None
    fallback = pick_layout("Generic USB Joystick", "03000000790000000600000010010000")
    assert fallback.controls == XBOX.controls and "no family" in fallback.origin


def test_calibration_overrides_single_controls_and_refuses_bad_ones() -> None:
    layout = PLAYSTATION.with_overrides({"axes": {"right_trigger": 4},
                                         "buttons": {"a": "b2", "dpad_left": "h0.8"}})
    assert layout.controls["right_trigger"] == Source("axis", 4)
    assert layout.controls["a"] == Source("button", 2)
    assert layout.controls["b"] == PLAYSTATION.controls["b"]  # the rest unchanged
    assert "calibration" in layout.origin and PLAYSTATION.with_overrides({}) is PLAYSTATION
    bad: list[tuple[dict[str, Any], str]] = [
        ({"axes": {"throttle": 2}}, "unknown control 'throttle'"),
        ({"buttons": {"a": -1}}, "index >= 0"),
        ({"buttons": {"a": "q7"}}, "not an SDL input"),
        ({"buttons": {"a": "b1~"}}, "only an axis"),
        ({"axes": [1, 2]}, "must map control names")]
    for offsets, match in bad:
        with pytest.raises(CalibrationError, match=match):
            PLAYSTATION.with_overrides(offsets)


def test_sources_round_trip_and_missing_inputs_read_nothing() -> None:
    for text in ("a2", "+a2", "-a0", "a1~", "b7", "h0.4"):
        assert Source.parse(text).text() == text
    assert Source.parse("a1~").value([0.0, 0.5], [], []) == -0.5
    named, held = XBOX.read([0.1], [], [])  # a pad with one axis, no buttons, no hat
    assert named == {"left_x": 0.1} and held == frozenset()


def test_command_line_maps_become_calibration_offsets() -> None:
    from clients.controller_bridge.gamepad_layouts import merged_offsets, overrides_from_pairs

    overrides = overrides_from_pairs(["right_trigger = a4", "a=b1", "dpad_left=h0.8"])
    assert overrides == {"axes": {"right_trigger": "a4"},
                         "buttons": {"a": "b1", "dpad_left": "h0.8"}}
    merged = merged_offsets({"dead_zone": 0.2, "buttons": {"a": 0, "b": 2}}, overrides)
    assert merged == {"dead_zone": 0.2, "axes": {"right_trigger": "a4"},
                      "buttons": {"a": "b1", "b": 2, "dpad_left": "h0.8"}}
    assert PLAYSTATION.with_overrides(merged).controls["right_trigger"] == Source("axis", 4)
    for pair, match in [("a", "CONTROL=INPUT"), ("throttle=a1", "unknown control"),
                        ("a=z9", "not an SDL input")]:
        with pytest.raises(CalibrationError, match=match):
            overrides_from_pairs([pair])
