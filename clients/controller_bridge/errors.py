"""The closed set of errors the controller bridge raises; all are `clients.session.ClientError`s."""

from __future__ import annotations

from clients.session.errors import ClientError


class ControllerBridgeError(ClientError):
    """Root of every error raised on purpose by `clients.controller_bridge`."""


class DeviceUnavailable(ControllerBridgeError):
    """The asked-for device is not there (package not installed, nothing plugged in, no TTY)."""


class CalibrationError(ControllerBridgeError):
    """A calibration that cannot be used (not a rotation, bad scale) or could not be stored."""
