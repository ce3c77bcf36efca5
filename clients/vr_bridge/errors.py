"""The closed set of errors the VR bridge raises; all are `clients.session.ClientError`s."""

from __future__ import annotations

from clients.session.errors import ClientError


class VRBridgeError(ClientError):
    """Root of every error raised on purpose by `clients.vr_bridge`."""


class HandSourceUnavailable(VRBridgeError):
    """The hand-tracking source cannot be used (package missing, device unreachable)."""


class InvalidHandData(VRBridgeError):
    """A device frame that does not have the shape or values of a tracked hand."""


class RecordingFormatError(VRBridgeError):
    """A recording file that is not in the documented format (see `recording`)."""
