"""The protocol's 21 hand keypoints.

Order is MediaPipe Hands' (index = position in ``HAND_KEYPOINT_NAMES``). Positions are metres in the
*wrist frame*: origin at the wrist joint, axes those of the wrist pose sent beside them. Bridges
convert their device's joint set (OpenXR/WebXR, Apple Vision Pro) to this order; see
``docs/protocol.md``.
"""

HAND_KEYPOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip",
    "index_mcp", "index_pip", "index_dip", "index_tip",
    "middle_mcp", "middle_pip", "middle_dip", "middle_tip",
    "ring_mcp", "ring_pip", "ring_dip", "ring_tip",
    "pinky_mcp", "pinky_pip", "pinky_dip", "pinky_tip",
)
NUM_HAND_KEYPOINTS: int = len(HAND_KEYPOINT_NAMES)
FINGERTIP_INDICES: tuple[int, ...] = (4, 8, 12, 16, 20)
