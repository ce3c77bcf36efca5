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
is opened. Which raw axis, button or hat is which control depends on the pad: the layout comes
from SDL's mapping database, or the pad's family (Xbox, PlayStation, Switch Pro), and a
calibration's ``offsets["axes"]`` / ``offsets["buttons"]`` override single controls
(`clients.controller_bridge.gamepad_layouts`); ``offsets["dead_zone"]`` sets the sticks' dead
zone. ``tandem-controller-bridge inspect`` shows a pad's live readings and the layout picked.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from clients.controller_bridge.commands import ControlFrame, dead_zone
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.errors import CalibrationError, DeviceUnavailable
from clients.controller_bridge.gamepad_layouts import GamepadLayout, pick_layout
from protocol import IntentKind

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


RawReading = tuple[list[float], list[bool], list[tuple[int, int]]]
"""A joystick's axes, buttons and hats, in pygame's index order."""


def sdl_mapping(pygame: Any, index: int) -> dict[str, str] | None:
    """SDL's GameController mapping of joystick `index`, when SDL's database knows the pad (and
    this pygame has its ``_sdl2.controller`` module); None otherwise."""
    try:
        from pygame._sdl2 import controller
    except ImportError:
        return None
    controller.init()
    if not controller.is_controller(index):
        return None
    pad = controller.Controller(index)
    try:
        return dict(pad.get_mapping())
    except pygame.error:
        return None
    finally:
        pad.quit()


class PygameGamepad(InputDevice):
    """The first (or ``index``-th) joystick pygame sees."""

    kind = "gamepad"

    def __init__(self, index: int = 0, mapping: GamepadMapping | None = None,
                 layout: GamepadLayout | None = None) -> None:
        self.index = index
        self.mapping = mapping or GamepadMapping()
        self._fixed_layout = layout
        self.base_layout: GamepadLayout | None = layout
        self.layout: GamepadLayout | None = layout
        self.guid = ""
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
        self.guid = str(self._joystick.get_guid())
        if self._fixed_layout is None:
            self.base_layout = pick_layout(self.model, self.guid,
                                           sdl_mapping(pygame, self.index))
            self.layout = self.base_layout

    def configure(self, offsets: dict[str, Any]) -> None:
        """Apply a calibration's offsets: ``axes`` / ``buttons`` overrides, ``dead_zone``."""
        if self.base_layout is not None:
            self.layout = self.base_layout.with_overrides(offsets)
        if "dead_zone" in offsets:
            try:
                dead = float(offsets["dead_zone"])
            except (TypeError, ValueError):
                raise CalibrationError(f"offsets['dead_zone'] must be a number, got "
                                       f"{offsets['dead_zone']!r}") from None
            if not 0.0 <= dead < 1.0:
                raise CalibrationError(f"offsets['dead_zone'] must be in [0, 1), got {dead}")
            self.mapping.dead_zone = dead

    def read_raw(self) -> RawReading:
        if self._joystick is None:
            raise DeviceUnavailable("gamepad: not opened")
        self._pygame.event.pump()
        js = self._joystick
        return ([float(js.get_axis(i)) for i in range(js.get_numaxes())],
                [bool(js.get_button(i)) for i in range(js.get_numbuttons())],
                [tuple(js.get_hat(i)) for i in range(js.get_numhats())])

    def read_state(self) -> GamepadState:
        axes, buttons, hats = self.read_raw()
        assert self.layout is not None  # set by open()
        named, held = self.layout.read(axes, buttons, hats)
        return GamepadState(axes=named, buttons=held)

    def poll(self) -> ControlFrame:
        return self.mapping.frame_for(self.read_state())

    def close(self) -> None:
        if self._pygame is not None:
            try:
                from pygame._sdl2 import controller
            except ImportError:
                pass
            else:
                controller.quit()  # `sdl_mapping` initialised it
            self._pygame.joystick.quit()
            self._pygame.display.quit()
            self._pygame = self._joystick = None

    def help(self) -> str:
        return ("left stick: move forward/back/left/right; LB/RB: down/up; right stick: yaw/"
                "pitch; d-pad: roll; right trigger: close the hand; A grasp, B take over, "
                "X hand back, Y mark success, Back reset, Start end episode")
