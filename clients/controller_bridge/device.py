"""The contract every input device of the controller bridge fulfils."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Literal

from clients.controller_bridge.commands import ControlFrame

DeviceKind = Literal["keyboard", "gamepad", "spacemouse"]


class InputDevice(ABC):
    """A source of `ControlFrame`s. Heavy or platform-specific packages are imported in `open`,
    never at module import, so the bridge runs wherever at least one device works."""

    kind: DeviceKind
    """What the server is told in ``device.kind`` (and what calibrations are stored under)."""

    @property
    @abstractmethod
    def model(self) -> str:
        """The concrete device (``"Xbox Wireless Controller"``); ``""`` when there is no such
        thing (a terminal keyboard)."""

    def open(self) -> None:
        """Acquire the device; raises `DeviceUnavailable` with what is missing. An optional
        hook: by default there is nothing to acquire."""
        return None

    @abstractmethod
    def poll(self) -> ControlFrame:
        """Everything that happened since the last poll, as one frame. Never blocks."""

    def close(self) -> None:
        """Release the device (restore the terminal, close the joystick). Idempotent. An optional
        hook: by default there is nothing to release."""
        return None

    def help(self) -> str:
        """One paragraph for the operator: which control does what."""
        return ""
