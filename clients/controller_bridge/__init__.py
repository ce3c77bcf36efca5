"""Controller bridge: keyboard, gamepad and SpaceMouse -> the protocol's controller input.

Each device is a small `InputDevice` (heavy packages imported on open) whose pure mapping turns
raw events into a `ControlFrame`; `VirtualController` integrates frames into a 6-DoF pose with
an automatic clutch; `run_controller_bridge` streams it through a `clients.session.SessionClient`.
`PoseCalibration` (rotation, scale, per-device offsets) is applied before sending and stored per
operator and device on the server. Imports `protocol` and `clients.session` only.
"""

from clients.controller_bridge.calibration import (
    CalibrationStore,
    DeviceKey,
    PoseCalibration,
    forward_alignment,
)
from clients.controller_bridge.commands import ControlFrame, merge_frames
from clients.controller_bridge.device import InputDevice
from clients.controller_bridge.discovery import Finding, discover
from clients.controller_bridge.errors import (
    CalibrationError,
    ControllerBridgeError,
    DeviceUnavailable,
)
from clients.controller_bridge.runtime import BridgeOptions, BridgeStats, run_controller_bridge
from clients.controller_bridge.virtual_controller import ControllerSample, VirtualController

__all__ = [
    "BridgeOptions",
    "BridgeStats",
    "CalibrationError",
    "CalibrationStore",
    "ControlFrame",
    "ControllerBridgeError",
    "ControllerSample",
    "DeviceKey",
    "DeviceUnavailable",
    "Finding",
    "InputDevice",
    "PoseCalibration",
    "VirtualController",
    "discover",
    "forward_alignment",
    "merge_frames",
    "run_controller_bridge",
]
