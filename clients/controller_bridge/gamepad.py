"""Gamepad: sticks command velocities, the right trigger closes the hand, buttons send intents.

Mapping (robot base axes, ``z_up``)::

    left stick          forward/back (+x/-x), left/right (+y/-y)
    LB / RB (held)      down / up (-z/+z)
    right stick         yaw (left/right), pitch (push = nose down)
    d-pad left/right    roll
    right trigger       hand closure 0..1 (absolute)
    A  request grasp    B  take over    X  hand back    Y  mark success
    Back  reset         Start  end episode

Motion engages the automatic clutch (see `virtual_controller`). The reader uses pygame's
joystick API (``pip install tandem-controller-bridge[gamepad]``), imported only when a gamepad
is opened; `PYGAME_LAYOUT` is SDL's layout for XInput-style pads on Linux and Windows, and a
calibration's ``offsets["axes"]`` / ``offsets["buttons"]`` override it for other pads.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from clients.controller_bridge.commands import ControlFrame, dead_zone
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.errors import DeviceUnavailable
from protocol import IntentKind

AXES = ("left_x", "left_y", "right_x", "right_y", "left_trigger", "right_trigger")
BUTTON_INTENTS: dict[str, IntentKind] = {
    "a": IntentKind.REQUEST_GRASP, "b": IntentKind.TAKE_OVER, "x": IntentKind.HAND_BACK,
    "y": IntentKind.MARK_SUCCESS, "back": IntentKind.RESET, "start": IntentKind.END_EPISODE,
}


@dataclass(frozen=True)
class GamepadState:
    """Named axes (sticks -1..1 with +y = pulled towards the operator, as SDL reports them;
    triggers 0 released .. 1 fully pressed) and the names of the buttons held."""

    axes: dict[str, float] = field(default_factory=dict)
    buttons: frozenset[str] = frozenset()

    def axis(self, name: str) -> float:
        return float(self.axes.get(name, 0.0))


@dataclass
class GamepadMapping:
    max_linear: float = 0.15
    """m/s at full stick deflection."""
    max_angular: float = 0.8
    """rad/s at full stick deflection."""
    dead_zone: float = 0.12
    _held: frozenset[str] = field(default=frozenset(), repr=False)

    def frame_for(self, state: GamepadState) -> ControlFrame:
        dz = self.dead_zone
        forward = -dead_zone(state.axis("left_y"), dz)
        left = -dead_zone(state.axis("left_x"), dz)
        up = (1.0 if "rb" in state.buttons else 0.0) - (1.0 if "lb" in state.buttons else 0.0)
        yaw = -dead_zone(state.axis("right_x"), dz)
        pitch = -dead_zone(state.axis("right_y"), dz)
        roll = ((1.0 if "dpad_right" in state.buttons else 0.0)
                - (1.0 if "dpad_left" in state.buttons else 0.0))
        pressed = state.buttons - self._held
        self._held = state.buttons
        intents = tuple(BUTTON_INTENTS[b] for b in sorted(pressed) if b in BUTTON_INTENTS)
        v, w = self.max_linear, self.max_angular
        return ControlFrame(
            linear=(forward * v, left * v, up * v),
            angular=(roll * w, pitch * w, yaw * w),
            trigger=min(1.0, max(0.0, dead_zone(state.axis("right_trigger"), 0.02))),
            intents=intents,
            buttons=tuple(sorted(state.buttons)),
        )


# SDL joystick indices of an XInput-style pad (Xbox, and most pads in XInput mode).
PYGAME_LAYOUT: dict[str, Any] = {
    "axes": {"left_x": 0, "left_y": 1, "left_trigger": 2, "right_x": 3, "right_y": 4,
             "right_trigger": 5},
    "triggers_rest_at_minus_one": True,
    "buttons": {"a": 0, "b": 1, "x": 2, "y": 3, "lb": 4, "rb": 5, "back": 6, "start": 7,
                "left_stick": 9, "right_stick": 10},
}


def state_from_raw(axes: list[float], buttons: list[bool], hat: tuple[int, int],
                   layout: dict[str, Any] = PYGAME_LAYOUT) -> GamepadState:
    """Raw joystick readings (pygame's index order) -> named `GamepadState`."""
    named: dict[str, float] = {}
    for name, index in layout["axes"].items():
        if index < len(axes):
            value = float(axes[index])
            if name.endswith("_trigger") and layout.get("triggers_rest_at_minus_one", False):
                value = (value + 1.0) / 2.0  # SDL reports triggers -1 (rest) .. 1 (pressed)
            named[name] = value
    held = {name for name, index in layout["buttons"].items()
            if index < len(buttons) and buttons[index]}
    if hat[0] < 0:
        held.add("dpad_left")
    elif hat[0] > 0:
        held.add("dpad_right")
    return GamepadState(axes=named, buttons=frozenset(held))


class PygameGamepad(InputDevice):
    """The first (or ``index``-th) joystick pygame sees."""

    kind = "gamepad"

    def __init__(self, index: int = 0, mapping: GamepadMapping | None = None,
                 layout: dict[str, Any] | None = None) -> None:
        self.index = index
        self.mapping = mapping or GamepadMapping()
        self.layout = layout or PYGAME_LAYOUT
        self._joystick: Any = None
        self._pygame: Any = None

    @property
    def model(self) -> str:
        return "" if self._joystick is None else str(self._joystick.get_name())

    def open(self) -> None:
        # A terminal program has no window: SDL's dummy video driver satisfies pygame's event
        # pump, and background joystick events must be allowed or SDL drops them unfocused.
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_JOYSTICK_ALLOW_BACKGROUND_EVENTS", "1")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        try:
            import pygame
        except ImportError:
            raise DeviceUnavailable(
                "gamepad: pygame is not installed (pip install 'tandem-controller-bridge[gamepad]')"
            ) from None
        pygame.display.init()
        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if count <= self.index:
            raise DeviceUnavailable(f"gamepad: pygame sees {count} joystick(s), "
                                    f"none at index {self.index}")
        self._pygame = pygame
        self._joystick = pygame.joystick.Joystick(self.index)
        self._joystick.init()

    def poll(self) -> ControlFrame:
        if self._joystick is None:
            raise DeviceUnavailable("gamepad: not opened")
        self._pygame.event.pump()
        js = self._joystick
        axes = [js.get_axis(i) for i in range(js.get_numaxes())]
        buttons = [bool(js.get_button(i)) for i in range(js.get_numbuttons())]
        hat = js.get_hat(0) if js.get_numhats() else (0, 0)
        return self.mapping.frame_for(state_from_raw(axes, buttons, hat, self.layout))

    def close(self) -> None:
        if self._pygame is not None:
            self._pygame.joystick.quit()
            self._pygame.display.quit()
            self._pygame = self._joystick = None

    def help(self) -> str:
        return ("left stick: move forward/back/left/right; LB/RB: down/up; right stick: yaw/"
                "pitch; d-pad: roll; right trigger: close the hand; A grasp, B take over, "
                "X hand back, Y mark success, Back reset, Start end episode")
