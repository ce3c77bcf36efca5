"""VR bridge: tracked hands (Apple Vision Pro via avp-stream, or a recording) -> the protocol.

- `avp_hand`: an avp_stream frame -> `HandSample` (wrist pose in the y_up tracking frame, the 21
  keypoints in the wrist frame; see `clients.vr_bridge.avp` for the frames).
- `PinchClutch`: the other hand's pinch -> clutch intents.
- `AvpStreamSource` (`avp_source`): a live headset, connected within a timeout; `tracking` judges
  whether a frame holds a tracked hand (avp_stream has no flag for it).
- `RecordingWriter` / `read_recording`: the JSON Lines recording format (`recording`).
- `replay`: a recording at its original timing; `stream_hands`: a live source, latest-wins.

WebXR hand tracking lives in the browser page (`server/web/static/js/xr_input.js`) and maps
joints with the same table (`protocol.hand_layouts`). Imports `protocol`, `clients.session` and
the controller bridge's calibration only.
"""

from clients.vr_bridge.avp import PinchClutch, avp_hand, pinch_strength
from clients.vr_bridge.avp_source import AvpStreamSource
from clients.vr_bridge.errors import (
    HandSourceUnavailable,
    InvalidHandData,
    RecordingFormatError,
    VRBridgeError,
)
from clients.vr_bridge.hand_sample import HandSample
from clients.vr_bridge.recording import (
    HandRecording,
    RecordingHeader,
    RecordingWriter,
    parse_recording,
    read_recording,
)
from clients.vr_bridge.replay import ReplayOptions, ReplayStats, replay
from clients.vr_bridge.runtime import StreamStats, stream_hands
from clients.vr_bridge.sender import MessageSender, hand_message, intent_message

__all__ = [
    "AvpStreamSource",
    "HandRecording",
    "HandSample",
    "HandSourceUnavailable",
    "InvalidHandData",
    "MessageSender",
    "PinchClutch",
    "RecordingFormatError",
    "RecordingHeader",
    "RecordingWriter",
    "ReplayOptions",
    "ReplayStats",
    "StreamStats",
    "VRBridgeError",
    "avp_hand",
    "hand_message",
    "intent_message",
    "parse_recording",
    "pinch_strength",
    "read_recording",
    "replay",
    "stream_hands",
]
