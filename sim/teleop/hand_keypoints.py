"""The 21 hand keypoints Tandem retargets from, and conversions from device joint sets.

Order (index: name) is MediaPipe Hands', the de-facto common denominator of hand trackers::

     0 wrist
     1 thumb_cmc    2 thumb_mcp    3 thumb_ip     4 thumb_tip
     5 index_mcp    6 index_pip    7 index_dip    8 index_tip
     9 middle_mcp  10 middle_pip  11 middle_dip  12 middle_tip
    13 ring_mcp    14 ring_pip    15 ring_dip    16 ring_tip
    17 pinky_mcp   18 pinky_pip   19 pinky_dip   20 pinky_tip

Device joint sets map in by dropping what MediaPipe lacks (palm, metacarpal bases):

- OpenXR ``XR_EXT_hand_tracking`` (26 joints, palm first): a joint sits at the proximal end of
  the bone it names, so THUMB_METACARPAL = thumb CMC, THUMB_PROXIMAL = MCP, THUMB_DISTAL = IP;
  INDEX_PROXIMAL = MCP, INTERMEDIATE = PIP, DISTAL = DIP. The finger METACARPAL joints (at the
  wrist end of the palm) have no MediaPipe counterpart.
- WebXR hands (25 joints) are OpenXR's without the palm.
- Apple Vision Pro (visionOS `HandSkeleton`, as streamed by avp_stream: 25 joints, wrist first;
  ARKit's full skeleton adds forearmWrist, forearmArm = 27): thumbKnuckle = CMC,
  thumbIntermediateBase = MCP, thumbIntermediateTip = IP; fingerKnuckle = MCP,
  IntermediateBase = PIP, IntermediateTip = DIP; the finger metacarpals are dropped.

Inputs may be positions ``(..., N, 3)`` or 4x4 joint poses ``(..., N, 4, 4)`` (OpenXR and avp_stream
give poses; only the translation is used), in any frame.

Hand frame. `to_hand_frame` expresses keypoints in Tandem's *hand frame*, re-estimated from the
keypoints themselves so that it does not depend on how a device orients its wrist joint:

- origin at the wrist keypoint;
- +x the palm normal, pointing out of the palm (the side the fingers close towards);
- +z from the wrist towards the middle-finger MCP (made orthogonal to x): along the fingers;
- +y = z × x: towards the thumb on a right hand, towards the little finger on a left hand.

This is the MANO-style convention of dex-retargeting, and it is the frame of the Ability hand's
`base_link` in mani-skill's standalone hand URDF, so retargeting compares like with like.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

# The device tables live in the protocol (bridges may not import sim); re-exported here so the
# retargeting code and its callers keep one import path.
from protocol.hand_layouts import (
    ARKIT_JOINT_NAMES,
    LAYOUTS,
    OPENXR_JOINT_NAMES,
    VISIONOS_JOINT_NAMES,
    WEBXR_JOINT_NAMES,
    HandLayout,
    InvalidHandJoints,
)
from protocol.hand_layouts import keypoints_from as _protocol_keypoints_from
from sim.teleop.errors import InvalidKeypointsError

Handedness = Literal["right", "left"]

KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)
NUM_KEYPOINTS = len(KEYPOINT_NAMES)
WRIST = 0
INDEX_MCP, MIDDLE_MCP, PINKY_MCP = 5, 9, 17
FINGERTIPS: tuple[int, ...] = (4, 8, 12, 16, 20)  # thumb, index, middle, ring, pinky

__all__ = [
    "ARKIT_JOINT_NAMES", "FINGERTIPS", "KEYPOINT_NAMES", "LAYOUTS", "NUM_KEYPOINTS",
    "OPENXR_JOINT_NAMES", "VISIONOS_JOINT_NAMES", "WEBXR_JOINT_NAMES", "HandLayout", "Handedness",
    "from_mediapipe", "from_openxr", "from_visionos", "from_webxr", "hand_frame",
    "keypoints_from", "to_hand_frame",
]


def keypoints_from(joints: np.ndarray, layout: str) -> np.ndarray:
    """The 21 keypoint positions ``(..., 21, 3)`` of a device's joints in `layout`
    (one of `LAYOUTS`: mediapipe, openxr, webxr, visionos (avp_stream), arkit)."""
    try:
        return _protocol_keypoints_from(joints, layout)
    except InvalidHandJoints as exc:
        raise InvalidKeypointsError(str(exc)) from None


def from_mediapipe(joints: np.ndarray) -> np.ndarray:
    """MediaPipe's 21 landmarks are already the keypoints (validated, as float64)."""
    return keypoints_from(joints, "mediapipe")


def from_openxr(joints: np.ndarray) -> np.ndarray:
    """21 keypoints from OpenXR's 26 hand joints (XR_EXT_hand_tracking order, palm first)."""
    return keypoints_from(joints, "openxr")


def from_webxr(joints: np.ndarray) -> np.ndarray:
    """21 keypoints from WebXR's 25 hand joints (OpenXR's without the palm)."""
    return keypoints_from(joints, "webxr")


def from_visionos(joints: np.ndarray) -> np.ndarray:
    """21 keypoints from Apple Vision Pro's 25 skeleton joints (avp_stream ``*_fingers``)."""
    return keypoints_from(joints, "visionos")


def hand_frame(keypoints: np.ndarray, handedness: Handedness = "right") -> np.ndarray:
    """4x4 pose of the hand frame (see module docstring) in the keypoints' frame."""
    points = _single_hand(keypoints)
    if handedness not in ("right", "left"):
        raise InvalidKeypointsError(f"handedness must be 'right' or 'left', got {handedness!r}")
    wrist = points[WRIST]
    to_index, to_pinky = points[INDEX_MCP] - wrist, points[PINKY_MCP] - wrist
    normal = np.cross(to_index, to_pinky)
    if handedness == "left":
        normal = -normal
    normal_length = np.linalg.norm(normal)
    along = points[MIDDLE_MCP] - wrist
    if normal_length < 1e-9 or np.linalg.norm(along) < 1e-6:
        raise InvalidKeypointsError("degenerate hand: wrist and MCP keypoints are collinear")
    x = normal / normal_length
    z = along - (along @ x) * x
    z_length = np.linalg.norm(z)
    if z_length < 1e-6:
        raise InvalidKeypointsError("degenerate hand: middle MCP lies on the palm normal")
    z /= z_length
    frame = np.eye(4)
    frame[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    frame[:3, 3] = wrist
    return frame


def to_hand_frame(keypoints: np.ndarray, handedness: Handedness = "right") -> np.ndarray:
    """(21, 3) keypoints expressed in the hand frame estimated from them."""
    points = _single_hand(keypoints)
    frame = hand_frame(points, handedness)
    return (points - frame[:3, 3]) @ frame[:3, :3]


def _single_hand(keypoints: np.ndarray) -> np.ndarray:
    points = np.asarray(keypoints, dtype=np.float64)
    if points.shape != (NUM_KEYPOINTS, 3):
        raise InvalidKeypointsError(
            f"expected {NUM_KEYPOINTS} keypoints of shape ({NUM_KEYPOINTS}, 3), got {points.shape}"
        )
    if not np.all(np.isfinite(points)):
        raise InvalidKeypointsError("keypoints have non-finite entries")
    return points
