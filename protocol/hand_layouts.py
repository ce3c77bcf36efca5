"""Device hand-joint layouts -> the protocol's 21 keypoints (pure numpy; no simulator).

Every hand tracker names and orders its joints its own way; the protocol speaks MediaPipe's 21
keypoints (`protocol.hand.HAND_KEYPOINT_NAMES`) in the wrist frame. This module holds the tables
that map each device's joint set to those 21 and the conversion from device joint poses to a
wrist pose plus wrist-frame keypoints. It lives in `protocol` so that bridges (which may import
nothing but the protocol) and the simulator's retargeting (`sim.teleop.hand_keypoints`
re-exports it) use one and the same table; the browser page receives it as JSON from the
server (`GET /web/hand_layouts.json`) for the same reason.

Device joint sets map in by dropping what MediaPipe lacks (palm, finger metacarpal bases):

- OpenXR ``XR_EXT_hand_tracking`` (26 joints, palm first): a joint sits at the proximal end of
  the bone it names, so THUMB_METACARPAL = thumb CMC, THUMB_PROXIMAL = MCP, THUMB_DISTAL = IP;
  INDEX_PROXIMAL = MCP, INTERMEDIATE = PIP, DISTAL = DIP.
- WebXR hands (25 joints) are OpenXR's without the palm; the WebXR joint *strings* are the
  lower-case, dash-separated forms (``index-finger-phalanx-proximal``), see `WEBXR_JOINT_IDS`.
- Apple Vision Pro (visionOS ``HandSkeleton`` as streamed by avp_stream: 25 joints, wrist
  first; ARKit's full skeleton adds forearmWrist and forearmArm = 27): thumbKnuckle = CMC,
  thumbIntermediateBase = MCP, thumbIntermediateTip = IP; fingerKnuckle = MCP,
  IntermediateBase = PIP, IntermediateTip = DIP.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from protocol.errors import ProtocolError
from protocol.hand import HAND_KEYPOINT_NAMES, NUM_HAND_KEYPOINTS


class InvalidHandJoints(ProtocolError, ValueError):
    """Device hand joints of the wrong shape, non-finite, degenerate, or of an unknown layout."""

    code = "invalid_hand"


_FINGERS_OPENXR = ("INDEX", "MIDDLE", "RING", "LITTLE")
OPENXR_JOINT_NAMES: tuple[str, ...] = (
    "PALM", "WRIST",
    "THUMB_METACARPAL", "THUMB_PROXIMAL", "THUMB_DISTAL", "THUMB_TIP",
    *(f"{finger}_{bone}" for finger in _FINGERS_OPENXR
      for bone in ("METACARPAL", "PROXIMAL", "INTERMEDIATE", "DISTAL", "TIP")),
)
WEBXR_JOINT_NAMES: tuple[str, ...] = OPENXR_JOINT_NAMES[1:]
_WEBXR_FINGERS = {"INDEX": "index-finger", "MIDDLE": "middle-finger", "RING": "ring-finger",
                  "LITTLE": "pinky-finger"}
_WEBXR_BONES = {"METACARPAL": "metacarpal", "PROXIMAL": "phalanx-proximal",
                "INTERMEDIATE": "phalanx-intermediate", "DISTAL": "phalanx-distal", "TIP": "tip"}


def _webxr_id(openxr_name: str) -> str:
    if openxr_name == "WRIST":
        return "wrist"
    finger, bone = openxr_name.split("_", 1)
    if finger == "THUMB":
        # WebXR's thumb has no intermediate phalanx: metacarpal, proximal, distal, tip.
        return f"thumb-{_WEBXR_BONES[bone]}"
    return f"{_WEBXR_FINGERS[finger]}-{_WEBXR_BONES[bone]}"


WEBXR_JOINT_IDS: tuple[str, ...] = tuple(_webxr_id(name) for name in WEBXR_JOINT_NAMES)
"""The WebXR Hand Input joint strings (``XRHand`` iteration order), index-aligned with
`WEBXR_JOINT_NAMES`."""

_FINGERS_VISIONOS = ("indexFinger", "middleFinger", "ringFinger", "littleFinger")
VISIONOS_JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumbKnuckle", "thumbIntermediateBase", "thumbIntermediateTip", "thumbTip",
    *(f"{finger}{part}" for finger in _FINGERS_VISIONOS
      for part in ("Metacarpal", "Knuckle", "IntermediateBase", "IntermediateTip", "Tip")),
)
ARKIT_JOINT_NAMES: tuple[str, ...] = VISIONOS_JOINT_NAMES + ("forearmWrist", "forearmArm")


@dataclass(frozen=True)
class HandLayout:
    """A device's joint set and, for each of the 21 keypoints, which of its joints to take."""

    name: str
    joint_names: tuple[str, ...]
    keypoint_joints: tuple[str, ...]
    """21 names from `joint_names`, in `HAND_KEYPOINT_NAMES` order."""

    def __post_init__(self) -> None:
        if len(self.keypoint_joints) != NUM_HAND_KEYPOINTS:
            raise InvalidHandJoints(f"layout {self.name} maps {len(self.keypoint_joints)} "
                                    f"keypoints, not {NUM_HAND_KEYPOINTS}")
        missing = set(self.keypoint_joints) - set(self.joint_names)
        if missing:
            raise InvalidHandJoints(f"layout {self.name} maps unknown joints {sorted(missing)}")

    @property
    def num_joints(self) -> int:
        return len(self.joint_names)

    @property
    def indices(self) -> np.ndarray:
        """(21,) index into the device's joints of each keypoint."""
        return np.array([self.joint_names.index(name) for name in self.keypoint_joints])


def _openxr_keypoints() -> tuple[str, ...]:
    thumb = ("THUMB_METACARPAL", "THUMB_PROXIMAL", "THUMB_DISTAL", "THUMB_TIP")
    fingers = tuple(f"{finger}_{bone}" for finger in _FINGERS_OPENXR
                    for bone in ("PROXIMAL", "INTERMEDIATE", "DISTAL", "TIP"))
    return ("WRIST", *thumb, *fingers)


def _visionos_keypoints() -> tuple[str, ...]:
    thumb = ("thumbKnuckle", "thumbIntermediateBase", "thumbIntermediateTip", "thumbTip")
    fingers = tuple(f"{finger}{part}" for finger in _FINGERS_VISIONOS
                    for part in ("Knuckle", "IntermediateBase", "IntermediateTip", "Tip"))
    return ("wrist", *thumb, *fingers)


LAYOUTS: dict[str, HandLayout] = {
    layout.name: layout
    for layout in (
        HandLayout("mediapipe", HAND_KEYPOINT_NAMES, HAND_KEYPOINT_NAMES),
        HandLayout("openxr", OPENXR_JOINT_NAMES, _openxr_keypoints()),
        HandLayout("webxr", WEBXR_JOINT_NAMES, _openxr_keypoints()),
        HandLayout("visionos", VISIONOS_JOINT_NAMES, _visionos_keypoints()),
        HandLayout("arkit", ARKIT_JOINT_NAMES, _visionos_keypoints()),
    )
}


def get_layout(name: str) -> HandLayout:
    """The layout called `name` (one of `LAYOUTS`)."""
    try:
        return LAYOUTS[name]
    except KeyError:
        raise InvalidHandJoints(
            f"unknown hand layout {name!r}; known: {', '.join(LAYOUTS)}") from None


def keypoints_from(joints: np.ndarray, layout: str) -> np.ndarray:
    """The 21 keypoint positions ``(..., 21, 3)`` of a device's joints in `layout`.

    `joints` are positions ``(..., N, 3)`` or 4x4 poses ``(..., N, 4, 4)`` (only their
    translation is used), in whatever frame they came in.
    """
    hand_layout = get_layout(layout)
    positions = _positions(joints, hand_layout)
    return positions[..., hand_layout.indices, :]


def wrist_frame_hand(joint_poses: np.ndarray, layout: str) -> tuple[np.ndarray, np.ndarray]:
    """(wrist pose 4x4, (21, 3) keypoints in the wrist frame) from one hand's joint poses.

    `joint_poses` are the device's ``(N, 4, 4)`` joint poses in one frame (the tracking space, or
    any frame rigidly attached to it); the wrist pose is returned in that frame, and the keypoints
    are expressed in the wrist joint's own frame, which is what `HandInput` carries.
    """
    hand_layout = get_layout(layout)
    poses = np.asarray(joint_poses, dtype=np.float64)
    n = hand_layout.num_joints
    if poses.shape != (n, 4, 4):
        raise InvalidHandJoints(
            f"{hand_layout.name} hand needs {n} joints as ({n}, 4, 4) poses, got {poses.shape}")
    if not np.all(np.isfinite(poses)):
        raise InvalidHandJoints(f"{hand_layout.name} hand joints have non-finite entries")
    wrist = poses[hand_layout.indices[0]]
    rotation = wrist[:3, :3]
    if not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-3) or np.linalg.det(rotation) < 0:
        raise InvalidHandJoints(f"{hand_layout.name} wrist joint is not a rigid rotation")
    points = poses[hand_layout.indices, :3, 3]
    keypoints = (points - wrist[:3, 3]) @ rotation
    return wrist.copy(), keypoints


def layouts_as_json() -> dict[str, object]:
    """The keypoint names and every layout as plain JSON (the browser page maps WebXR joints with
    it): ``{"keypoints": [...21 names], "layouts": {name: {"joints": [...],
    "keypoint_indices": [...21]}}}``; the WebXR layout adds its joint strings as ``joint_ids``."""
    layouts: dict[str, dict[str, list[int] | list[str]]] = {
        name: {"joints": list(layout.joint_names),
               "keypoint_indices": [int(i) for i in layout.indices]}
        for name, layout in LAYOUTS.items()
    }
    layouts["webxr"]["joint_ids"] = list(WEBXR_JOINT_IDS)
    return {"keypoints": list(HAND_KEYPOINT_NAMES), "layouts": layouts}


def _positions(joints: np.ndarray, layout: HandLayout) -> np.ndarray:
    array = np.asarray(joints, dtype=np.float64)
    n = layout.num_joints
    if array.ndim >= 3 and array.shape[-3:] == (n, 4, 4):
        positions = array[..., :3, 3]
    elif array.ndim >= 2 and array.shape[-2:] == (n, 3):
        positions = array
    else:
        raise InvalidHandJoints(
            f"{layout.name} hand needs {n} joints as (..., {n}, 3) positions or (..., {n}, 4, 4) "
            f"poses, got shape {array.shape}"
        )
    if not np.all(np.isfinite(positions)):
        raise InvalidHandJoints(f"{layout.name} hand joints have non-finite entries")
    return positions
