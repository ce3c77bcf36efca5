"""Keyboard in a terminal: each key press nudges the virtual controller or sends an intent.

A terminal delivers key presses (with the OS's auto-repeat while a key is held) but no key
releases, so keys are *steps*: tap to nudge, hold to move at the auto-repeat rate (typically
~30 presses/s: 1 cm steps make 30 cm/s). The automatic clutch of `VirtualController` engages on
the first step and lets go shortly after the last.

Bindings (robot base axes; the ``z_up`` frame)::

    w / s  or  up / down       forward / back (+x / -x)
    a / d  or  left / right    left / right   (+y / -y)
    r / f  or  PgUp / PgDn     up / down      (+z / -z)
    j / l                      yaw left / right     (about +z / -z)
    i / k                      pitch down / up      (about +y / -y)
    u / o                      roll left / right    (about -x / +x)
    c / v                      close / open the hand a quarter;  x: fully close / open
    g  request grasp   t  take over   b  hand back   n  reset
    y  mark success    e  end episode   q or Esc  quit
"""

from __future__ import annotations

import math
import os
import select
import sys
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Protocol

from clients.controller_bridge.commands import ControlFrame, merge_frames
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.errors import DeviceUnavailable
from protocol import IntentKind

# Escape sequences of the keys that have no character (xterm/VT100, what every terminal sends).
ESCAPE_SEQUENCES: dict[str, str] = {
    "\x1b[A": "up", "\x1b[B": "down", "\x1b[C": "right", "\x1b[D": "left",
    "\x1b[5~": "page_up", "\x1b[6~": "page_down",
}

_MOVES: dict[str, tuple[int, int]] = {  # key -> (axis, sign) of a translation step
    "w": (0, 1), "up": (0, 1), "s": (0, -1), "down": (0, -1),
    "a": (1, 1), "left": (1, 1), "d": (1, -1), "right": (1, -1),
    "r": (2, 1), "page_up": (2, 1), "f": (2, -1), "page_down": (2, -1),
}
_TURNS: dict[str, tuple[int, int]] = {  # key -> (axis, sign) of a rotation step
    "j": (2, 1), "l": (2, -1), "i": (1, 1), "k": (1, -1), "u": (0, -1), "o": (0, 1),
}
_INTENTS: dict[str, IntentKind] = {
    "g": IntentKind.REQUEST_GRASP, "t": IntentKind.TAKE_OVER, "b": IntentKind.HAND_BACK,
    "n": IntentKind.RESET, "y": IntentKind.MARK_SUCCESS, "e": IntentKind.END_EPISODE,
}
_QUIT_KEYS = frozenset({"q", "escape", "ctrl_c"})


@dataclass
class KeyboardMapping:
    """Key name -> `ControlFrame`. Pure: tested without a terminal."""

    step_m: float = 0.01
    step_rad: float = math.radians(5.0)
    trigger_step: float = 0.25
    _closed: bool = field(default=False, repr=False)

    def frame_for(self, key: str) -> ControlFrame | None:
        """The frame one press of `key` asks for, or ``None`` for an unbound key."""
        key = key.lower() if len(key) == 1 else key
        if key in _MOVES:
            axis, sign = _MOVES[key]
            step = [0.0, 0.0, 0.0]
            step[axis] = sign * self.step_m
            return ControlFrame(step_linear=(step[0], step[1], step[2]))
        if key in _TURNS:
            axis, sign = _TURNS[key]
            turn = [0.0, 0.0, 0.0]
            turn[axis] = sign * self.step_rad
            return ControlFrame(step_angular=(turn[0], turn[1], turn[2]))
        if key == "c":
            return ControlFrame(trigger_step=self.trigger_step)
        if key == "v":
            return ControlFrame(trigger_step=-self.trigger_step)
        if key == "x":
            self._closed = not self._closed
            return ControlFrame(trigger=1.0 if self._closed else 0.0)
        if key in _INTENTS:
            return ControlFrame(intents=(_INTENTS[key],))
        if key in _QUIT_KEYS:
            return ControlFrame(quit=True)
        return None

    def frame_for_keys(self, keys: Iterable[str]) -> ControlFrame:
        frames = [f for f in (self.frame_for(k) for k in keys) if f is not None]
        return merge_frames(frames)


def split_keys(data: str) -> list[str]:
    """Raw terminal input -> key names (characters, or names of escape sequences)."""
    keys: list[str] = []
    i = 0
    while i < len(data):
        if data[i] == "\x1b":
            for sequence, name in ESCAPE_SEQUENCES.items():
                if data.startswith(sequence, i):
                    keys.append(name)
                    i += len(sequence)
                    break
            else:
                keys.append("escape")
                i += 1
            continue
        keys.append("ctrl_c" if data[i] == "\x03" else data[i])
        i += 1
    return keys


class KeySource(Protocol):
    def open(self) -> None: ...
    def read_keys(self) -> list[str]: ...
    def close(self) -> None: ...


class TerminalKeys:
    """Key presses from the controlling terminal, in cbreak mode (no echo, no line buffering)."""

    def __init__(self, stream: int | None = None) -> None:
        self._fd = sys.stdin.fileno() if stream is None else stream
        self._saved: list | None = None

    def open(self) -> None:
        if not os.isatty(self._fd):
            raise DeviceUnavailable("keyboard: standard input is not a terminal")
        import termios
        import tty

        self._saved = termios.tcgetattr(self._fd)
        tty.setcbreak(self._fd)

    def read_keys(self) -> list[str]:
        chunks: list[bytes] = []
        while select.select([self._fd], [], [], 0)[0]:
            chunk = os.read(self._fd, 1024)
            if not chunk:
                break
            chunks.append(chunk)
        return split_keys(b"".join(chunks).decode(errors="replace"))

    def close(self) -> None:
        if self._saved is not None:
            import termios

            termios.tcsetattr(self._fd, termios.TCSADRAIN, self._saved)
            self._saved = None


class KeyboardDevice(InputDevice):
    kind = "keyboard"

    def __init__(self, keys: KeySource | None = None, mapping: KeyboardMapping | None = None
                 ) -> None:
        self.keys = keys if keys is not None else TerminalKeys()
        self.mapping = mapping or KeyboardMapping()

    @property
    def model(self) -> str:
        return "terminal"

    def open(self) -> None:
        self.keys.open()

    def poll(self) -> ControlFrame:
        return self.mapping.frame_for_keys(self.keys.read_keys())

    def close(self) -> None:
        self.keys.close()

    def help(self) -> str:
        return __doc__.split("Bindings", 1)[1].split("\n", 1)[1].rstrip() if __doc__ else ""
