"""A virtual joystick in pygame's own SDL (``SDL_JoystickAttachVirtualEx``, SDL >= 2.24; pygame
2.6.1 ships SDL 2.28.4), so the gamepad reader runs against the real pygame and SDL with no pad
plugged in: pygame lists it like a plugged-in pad, SDL gives it a GUID with the USB vendor and
product it is declared with, and the values set here are what pygame reads after its event
pump."""

from __future__ import annotations

import ctypes
import glob
import os
from typing import Any

import pytest

SDL_INIT_JOYSTICK = 0x200


class _Desc(ctypes.Structure):  # SDL_VirtualJoystickDesc, SDL_VIRTUAL_JOYSTICK_DESC_VERSION 1
    _fields_ = [("version", ctypes.c_uint16), ("type", ctypes.c_uint16),
                ("naxes", ctypes.c_uint16), ("nbuttons", ctypes.c_uint16),
                ("nhats", ctypes.c_uint16), ("vendor_id", ctypes.c_uint16),
                ("product_id", ctypes.c_uint16), ("padding", ctypes.c_uint16),
                ("button_mask", ctypes.c_uint32), ("axis_mask", ctypes.c_uint32),
                ("name", ctypes.c_char_p), ("userdata", ctypes.c_void_p),
                ("Update", ctypes.c_void_p), ("SetPlayerIndex", ctypes.c_void_p),
                ("Rumble", ctypes.c_void_p), ("RumbleTriggers", ctypes.c_void_p),
                ("SetLED", ctypes.c_void_p), ("SendEffect", ctypes.c_void_p)]


def pygame_sdl() -> tuple[Any, ctypes.CDLL]:
    """(pygame, the SDL library pygame runs on), or skip the test."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    pygame = pytest.importorskip("pygame")
    if pygame.get_sdl_version() < (2, 24, 0):
        pytest.skip(f"SDL {pygame.get_sdl_version()} has no virtual joysticks with USB ids")
    libs = glob.glob(os.path.join(os.path.dirname(pygame.__file__), os.pardir, "pygame.libs",
                                  "libSDL2-2*.so*"))
    if not libs:
        pytest.skip("this pygame build does not ship its SDL as a separate library")
    sdl = ctypes.CDLL(libs[0])  # the same, already loaded, library: one SDL state
    sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
    sdl.SDL_GetError.restype = ctypes.c_char_p
    for name in ("SDL_JoystickSetVirtualAxis", "SDL_JoystickSetVirtualButton",
                 "SDL_JoystickSetVirtualHat"):
        getattr(sdl, name).argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int]
    return pygame, sdl


class VirtualPad:
    """One virtual pad; `set` values, then let the reader pump pygame's events."""

    HAT_BITS = {(0, 1): 1, (1, 0): 2, (0, -1): 4, (-1, 0): 8, (0, 0): 0}

    def __init__(self, name: str, vendor: int, product: int, *, axes: int = 6,
                 buttons: int = 13, hats: int = 1) -> None:
        self.pygame, self.sdl = pygame_sdl()
        self.pygame.display.init()
        self.pygame.joystick.init()
        # A reference of our own on SDL's joystick subsystem: a reader's close (pygame's
        # joystick.quit) must not take the virtual pad with it between two opens.
        self.sdl.SDL_InitSubSystem(SDL_INIT_JOYSTICK)
        self._desc = _Desc(version=1, type=1, naxes=axes, nbuttons=buttons, nhats=hats,
                           vendor_id=vendor, product_id=product, name=name.encode())
        self.index = self.sdl.SDL_JoystickAttachVirtualEx(ctypes.byref(self._desc))
        if self.index < 0:
            raise RuntimeError(f"SDL_JoystickAttachVirtualEx: {self.sdl.SDL_GetError()!r}")
        self._joystick = self.sdl.SDL_JoystickOpen(self.index)

    def set(self, *, axes: dict[int, float] | None = None,
            buttons: dict[int, bool] | None = None,
            hats: dict[int, tuple[int, int]] | None = None) -> None:
        for axis, value in (axes or {}).items():
            raw = max(-32768, min(32767, round(value * 32767)))
            self.sdl.SDL_JoystickSetVirtualAxis(self._joystick, axis, raw)
        for button, held in (buttons or {}).items():
            self.sdl.SDL_JoystickSetVirtualButton(self._joystick, button, int(held))
        for hat, direction in (hats or {}).items():
            self.sdl.SDL_JoystickSetVirtualHat(self._joystick, hat, self.HAT_BITS[direction])

    def detach(self) -> None:
        self.sdl.SDL_JoystickClose(ctypes.c_void_p(self._joystick))
        self.sdl.SDL_JoystickDetachVirtual(self.index)
        self.sdl.SDL_QuitSubSystem(SDL_INIT_JOYSTICK)
