"""Apple Vision Pro hand tracking through the ``avp-stream`` package (``avp_stream``).

What avp_stream gives (``VisionProStreamer(ip).latest``, a dict refreshed by its gRPC thread):

- ``right_wrist`` / ``left_wrist``: ``(1, 4, 4)`` wrist (hand anchor) pose in its world frame,
  which is visionOS's world frame (+y up, -z forward, metres) premultiplied by its ``YUP2ZUP``
  axis change (+z up, +y forward);
- ``right_fingers`` / ``left_fingers``: ``(25, 4, 4)`` joint poses relative to that wrist, in
  visionOS ``HandSkeleton`` order (`protocol.hand_layouts.VISIONOS_JOINT_NAMES`; newer apps send
  27 with the two forearm joints, ARKit order);
- ``right_pinch_distance`` / ``left_pinch_distance``: thumb-tip to index-tip distance, metres.

What Tandem sends: the frame is put back to visionOS's own y-up world (undoing ``YUP2ZUP``) and
announced as ``device.frame = "y_up"``, the OpenXR/WebXR convention, so an AVP and a Quest feed
the server's alignment the same way. The wrist pose is that of the skeleton's wrist joint (joint
0 composed onto the anchor), and the 21 keypoints are the visionOS joints picked by the shared
layout table, expressed in that wrist joint's frame (`protocol.hand_layouts.wrist_frame_hand`).

Clutch: a tracked hand has no button, and the driving hand's own pinch must stay free to grasp,
so the other hand's pinch is the clutch (`PinchClutch`: engage below 2 cm, release above 4 cm,
and release when that hand is no longer tracked).

The reader of a live headset is `clients.vr_bridge.avp_source.AvpStreamSource`; which frames hold a
tracked hand at all is `clients.vr_bridge.tracking`'s call.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from clients.vr_bridge.errors import InvalidHandData
from clients.vr_bridge.hand_sample import Handedness, HandSample
from protocol import IntentKind
from protocol.hand_layouts import InvalidHandJoints, wrist_frame_hand

# avp_stream's axis change (its YUP2ZUP): z_up = YUP2ZUP @ y_up.
AVP_Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0],
                             [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
Z_UP_TO_Y_UP = AVP_Y_UP_TO_Z_UP.T
PINCH_OPEN_M, PINCH_CLOSED_M = 0.09, 0.02
"""Thumb-index distance of an open and of a pinched hand, for the 0..1 ``pinch`` value."""


def _matrix(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InvalidHandData(f"{name} is not numeric") from None
    if array.shape == (1, *shape):
        array = array[0]
    if array.shape != shape:
        raise InvalidHandData(f"{name} has shape {array.shape}, expected {shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidHandData(f"{name} has non-finite entries")
    return array


def pinch_strength(distance_m: float) -> float:
    """0 (open, >= 9 cm) .. 1 (pinched, <= 2 cm) from a thumb-index distance."""
    closure = (PINCH_OPEN_M - distance_m) / (PINCH_OPEN_M - PINCH_CLOSED_M)
    return float(np.clip(closure, 0.0, 1.0))


def avp_hand(latest: Mapping[str, Any], handedness: Handedness = "right") -> HandSample:
    """One hand of an avp_stream ``latest`` dict as a protocol hand sample (``y_up`` frame)."""
    anchor_z_up = _matrix(latest.get(f"{handedness}_wrist"), (4, 4), f"{handedness}_wrist")
    fingers = np.asarray(latest.get(f"{handedness}_fingers"), dtype=np.float64)
    layout = {25: "visionos", 27: "arkit"}.get(fingers.shape[0] if fingers.ndim == 3 else -1)
    if layout is None or fingers.shape[1:] != (4, 4):
        raise InvalidHandData(f"{handedness}_fingers has shape {fingers.shape}, expected "
                              "(25, 4, 4) or (27, 4, 4)")
    anchor = Z_UP_TO_Y_UP @ anchor_z_up
    try:
        wrist, keypoints = wrist_frame_hand(anchor @ fingers, layout)
    except InvalidHandJoints as exc:
        raise InvalidHandData(str(exc)) from None
    distance = latest.get(f"{handedness}_pinch_distance")
    pinch = None if distance is None else pinch_strength(float(distance))
    return HandSample.from_arrays(wrist, keypoints, handedness=handedness, pinch=pinch)


@dataclass
class PinchClutch:
    """Clutch intents from a pinch distance, with hysteresis so a trembling pinch does not
    chatter: engage below `engage_m`, release above `release_m`."""

    engage_m: float = 0.02
    release_m: float = 0.04
    engaged: bool = False

    def update(self, distance_m: float | None) -> IntentKind | None:
        """The intent this reading asks for; ``None`` for the distance means the clutch hand is
        not tracked, which releases an engaged clutch (nobody is holding it any more)."""
        if distance_m is None:
            if self.engaged:
                self.engaged = False
                return IntentKind.CLUTCH_RELEASE
            return None
        if not self.engaged and distance_m < self.engage_m:
            self.engaged = True
            return IntentKind.CLUTCH_ENGAGE
        if self.engaged and distance_m > self.release_m:
            self.engaged = False
            return IntentKind.CLUTCH_RELEASE
        return None
