"""Which devices are here, said plainly: what was found, and for what was not, why not.

Nothing here opens a device for use; it only looks (and imports the optional packages it
needs, so a missing package is reported rather than raised).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Finding:
    kind: str
    found: bool
    detail: str
    """What was found (model, path) or why nothing was."""

    def line(self) -> str:
        return f"  {'found' if self.found else 'not found':9}  {self.kind:10}  {self.detail}"


def find_keyboard() -> Finding:
    if os.isatty(sys.stdin.fileno()) if hasattr(sys.stdin, "fileno") else False:
        return Finding("keyboard", True, f"terminal {os.ttyname(sys.stdin.fileno())}")
    return Finding("keyboard", False, "standard input is not a terminal (run the bridge in one)")


def find_gamepads() -> list[Finding]:
    try:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
        import pygame
    except ImportError:
        return [Finding("gamepad", False, "pygame is not installed "
                        "(pip install 'tandem-controller-bridge[gamepad]')")]
    pygame.joystick.init()
    try:
        count = pygame.joystick.get_count()
        if count == 0:
            return [Finding("gamepad", False, "pygame sees no joystick (plugged in? paired?)")]
        return [_gamepad_finding(pygame, i) for i in range(count)]
    finally:
        pygame.joystick.quit()


def _gamepad_finding(pygame: Any, index: int) -> Finding:
    """One pad, with the layout the bridge would read it with."""
    from clients.controller_bridge.gamepad import sdl_mapping
    from clients.controller_bridge.gamepad_layouts import pick_layout

    joystick = pygame.joystick.Joystick(index)
    name, guid = str(joystick.get_name()), str(joystick.get_guid())
    layout = pick_layout(name, guid, sdl_mapping(pygame, index))
    return Finding("gamepad", True, f"#{index}: {name} (layout {layout.name}: {layout.origin})")


def find_spacenavd(path: str | None = None) -> list[Finding]:
    """spacenavd's socket, if the daemon runs (the bridge then reads the SpaceMouse through it)."""
    from clients.controller_bridge.spacemouse import SPNAV_SOCKET

    path = path or SPNAV_SOCKET
    if os.path.exists(path):
        return [Finding("spacemouse", True, f"through spacenavd ({path})")]
    return []


def find_spacemice() -> list[Finding]:
    via_daemon = find_spacenavd()
    try:
        import evdev
    except ImportError:
        return via_daemon or [Finding("spacemouse", False, "python-evdev is not installed "
                                      "(pip install 'tandem-controller-bridge[spacemouse]'; "
                                      "Linux only), and spacenavd is not running")]
    from clients.controller_bridge.spacemouse import grabbed_by_another, is_spacemouse

    paths = list(evdev.list_devices())
    found: list[Finding] = list(via_daemon)
    for path in paths:
        try:
            device = evdev.InputDevice(path)
        except OSError:
            continue
        try:
            if is_spacemouse(device.name):
                grabbed = grabbed_by_another(device)
                note = " (grabbed by another program, spacenavd?: no events reach a direct " \
                       "reader)" if grabbed else ""
                found.append(Finding("spacemouse", not grabbed or bool(via_daemon),
                                     f"{device.name} at {path}{note}"))
        except OSError:
            pass
        finally:
            device.close()
    if found:
        return found
    if not paths:
        reason = "no readable /dev/input/event* (none present, or no permission to read them)"
    else:
        reason = f"none of the {len(paths)} readable input devices is a 3Dconnexion device"
    return [Finding("spacemouse", False, reason)]


def discover() -> list[Finding]:
    return [find_keyboard(), *find_gamepads(), *find_spacemice()]


def report(findings: list[Finding]) -> str:
    return "\n".join(["devices:", *(f.line() for f in findings)])
