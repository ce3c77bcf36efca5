"""The hand pose a grasp is made of, and the flat vector the CVAE learns.

A grasp is the palm frame's pose ``T_base_palm`` at the moment the fingers close (palm frame =
the Ability hand's link ``base``: +z along the fingers, +y the palm normal) and the finger joint
targets the fingers close to. The CVAE sees it *relative to the object*: the wrist position
minus the centroid of the object's point cloud, the wrist rotation (base-frame axes) as 6D, and
the finger targets. The centroid is what the policy can compute at run time; the object's true
pose is never available to it.

Before closing, the hand waits at a pre-grasp `standoff` metres back along the palm normal, so
the final approach moves straight into the object along the direction the palm faces.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from policies.errors import PolicyInputError
from policies.geometry import rotation_from_6d, rotation_to_6d

POSE_DIM_WITHOUT_FINGERS = 9  # position (3) + 6D rotation (6)


@dataclass(frozen=True)
class HandPose:
    """A grasp in the robot base frame: palm pose (4x4) and closed finger targets."""

    wrist: np.ndarray  # (4, 4) T_base_palm
    fingers: np.ndarray  # (F,) finger joint targets in action order

    @property
    def palm_normal(self) -> np.ndarray:
        """(3,) unit vector the palm faces (the palm frame's +y), base frame."""
        return self.wrist[:3, 1]

    def pregrasp(self, standoff: float) -> np.ndarray:
        """4x4 palm pose `standoff` metres back from the grasp along the palm normal."""
        out = self.wrist.copy()
        out[:3, 3] -= standoff * self.palm_normal
        return out


def pose_dim(n_fingers: int) -> int:
    """Length of the CVAE's hand-pose vector."""
    return POSE_DIM_WITHOUT_FINGERS + n_fingers


def encode_hand_poses(wrists: np.ndarray, fingers: np.ndarray, centroids: np.ndarray) -> np.ndarray:
    """(B, 4, 4) wrists, (B, F) fingers, (B, 3) cloud centroids -> (B, 9 + F) vectors."""
    wrists = np.asarray(wrists, dtype=np.float64)
    fingers = np.asarray(fingers, dtype=np.float64)
    centroids = np.asarray(centroids, dtype=np.float64)
    if wrists.ndim != 3 or wrists.shape[1:] != (4, 4):
        raise PolicyInputError(f"wrists must be (B, 4, 4), got {wrists.shape}")
    batch = wrists.shape[0]
    if fingers.ndim != 2 or fingers.shape[0] != batch or centroids.shape != (batch, 3):
        raise PolicyInputError("wrists, fingers and centroids disagree on the batch size")
    relative = wrists[:, :3, 3] - centroids
    return np.concatenate([relative, rotation_to_6d(wrists[:, :3, :3]), fingers], axis=1)


def decode_hand_poses(
    vectors: np.ndarray, centroid: np.ndarray, finger_lower: np.ndarray, finger_upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(B, 9 + F) vectors around `centroid` (3,) -> (B, 4, 4) wrists and (B, F) finger targets
    clipped to the joint limits."""
    vectors = np.asarray(vectors, dtype=np.float64)
    wrists = np.zeros((vectors.shape[0], 4, 4))
    wrists[:, :3, :3] = rotation_from_6d(vectors[:, 3:9])
    wrists[:, :3, 3] = vectors[:, :3] + np.asarray(centroid, dtype=np.float64)
    wrists[:, 3, 3] = 1.0
    fingers = np.clip(vectors[:, 9:], finger_lower, finger_upper)
    return wrists, fingers
