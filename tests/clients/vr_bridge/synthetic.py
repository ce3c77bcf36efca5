"""avp_stream-shaped frames built from a synthetic hand (test data, made here, not recorded)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from protocol.hand_layouts import LAYOUTS
from sim.teleop.synthetic_hand import synthetic_hand

# avp_stream's YUP2ZUP, written out from its definition (z_up = M @ y_up).
YUP2ZUP = np.array([[1, 0, 0, 0], [0, 0, -1, 0], [0, 1, 0, 0], [0, 0, 0, 1]], dtype=float)


def rigid(rotvec: np.ndarray, translation: np.ndarray) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rotvec).as_matrix()
    pose[:3, 3] = translation
    return pose


def visionos_fingers(closure: float, rng: np.random.Generator, n_joints: int = 25
                     ) -> np.ndarray:
    """(n, 4, 4) joint poses relative to the hand anchor: joint 0 (wrist) slightly off the
    anchor, the picked joints at a synthetic hand's keypoints, metacarpals between."""
    keypoints = synthetic_hand(closure)
    wrist = rigid(rng.normal(scale=0.2, size=3), rng.normal(scale=0.01, size=3))
    joints = np.tile(np.eye(4), (n_joints, 1, 1))
    for j in range(n_joints):
        joints[j, :3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    indices = LAYOUTS["visionos"].indices
    for k, j in enumerate(indices):
        joints[j, :3, 3] = wrist[:3, :3] @ keypoints[k] + wrist[:3, 3]
    for metacarpal, knuckle in ((5, 6), (10, 11), (15, 16), (20, 21)):
        joints[metacarpal, :3, 3] = 0.5 * (joints[0, :3, 3] + joints[knuckle, :3, 3])
    joints[0] = wrist
    return joints


def avp_frame(anchor_y_up: np.ndarray, fingers: np.ndarray, pinch_m: float = 0.08,
              left_pinch_m: float = 0.08) -> dict[str, np.ndarray | float]:
    """What ``VisionProStreamer.latest`` holds for a right hand at `anchor_y_up` (visionOS's
    world frame) with `fingers` relative to it; the left hand mirrors it a little aside."""
    left_anchor = anchor_y_up.copy()
    left_anchor[0, 3] -= 0.3
    return {
        "right_wrist": (YUP2ZUP @ anchor_y_up)[None],
        "right_fingers": fingers,
        "left_wrist": (YUP2ZUP @ left_anchor)[None],
        "left_fingers": fingers,
        "head": (YUP2ZUP @ rigid(np.zeros(3), np.array([0.0, 1.6, 0.0])))[None],
        "right_pinch_distance": pinch_m,
        "left_pinch_distance": left_pinch_m,
    }
