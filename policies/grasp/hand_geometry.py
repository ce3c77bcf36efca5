"""Where the Ability hand is, in its palm frame, for collision and grasp-point reasoning.

Numbers are the bounds of the hand's collision meshes in the palm frame (link ``base``; +z along
the fingers, +y the palm normal), measured with Pinocchio from the xarm7_ability URDF shipped in
mani-skill: the palm block spans x in [-0.041, 0.042], y in [-0.031, 0.025], z in [0, 0.112]; open
fingertips reach z = 0.174; the arm's last link sits behind the palm (z < 0). Used for two
things: a cheap table-clearance test of a candidate, and the grasp point (where an object's
centre sits in a power grasp) that synthesis aims at.
"""

from __future__ import annotations

import itertools

import numpy as np

# The palm's inner face, along the palm normal: the palm's collision mesh ends 2.5 cm in front
# of the palm frame's origin plane (the same figure `sim.scripted.grasps` measured).
PALM_SURFACE_Y = 0.025
FINGER_REACH_Z = 0.174  # open fingertips, along the fingers
_PALM_CORNERS = np.array(list(itertools.product((-0.042, 0.042), (-0.031, 0.025), (0.0, 0.112))))
# The arm's last link behind the palm is a disc of radius ~0.04 around (-0.007, 0) at z = -0.027.
_FLANGE_RIM = np.array([
    [-0.007 + 0.04 * np.cos(a), 0.04 * np.sin(a), -0.027]
    for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)
])
_OPEN_FINGERTIPS = np.array([
    [-0.03, -0.016, 0.174], [-0.008, -0.018, 0.176], [0.014, -0.017, 0.173], [0.034, -0.013, 0.168],
])
# The point of the thumb's distal link that reaches furthest in front of the palm, on a grid of
# thumb rotation thumb_q1 (0 beside the palm -> -2.09 in opposition) x thumb flexion thumb_q2
# (0 -> 2.09), from Pinocchio forward kinematics of the collision mesh.
_THUMB_Q1 = np.linspace(0.0, -2.0943951, 7)
_THUMB_Q2 = np.linspace(0.0, 2.0943951, 5)
_THUMB_TIPS = np.array(  # one row per _THUMB_Q1, its five points by _THUMB_Q2
    [
        [[-0.068, 0.011, 0.05], [-0.082, 0.018, 0.088], [-0.059, 0.026, 0.101],
         [-0.031, 0.03, 0.095], [-0.01, 0.031, 0.081]],
        [[-0.097, 0.036, 0.07], [-0.077, 0.04, 0.091], [-0.054, 0.039, 0.101],
         [-0.028, 0.034, 0.095], [-0.015, 0.027, 0.077]],
        [[-0.089, 0.062, 0.069], [-0.072, 0.06, 0.093], [-0.044, 0.05, 0.1],
         [-0.028, 0.037, 0.085], [-0.045, 0.034, 0.063]],
        [[-0.071, 0.083, 0.069], [-0.05, 0.074, 0.091], [-0.033, 0.056, 0.092],
         [-0.042, 0.045, 0.056], [-0.041, 0.043, 0.05]],
        [[-0.04, 0.096, 0.067], [-0.027, 0.081, 0.092], [-0.02, 0.059, 0.089],
         [-0.03, 0.05, 0.054], [-0.027, 0.046, 0.048]],
        [[-0.012, 0.098, 0.067], [-0.002, 0.08, 0.092], [-0.007, 0.056, 0.088],
         [-0.017, 0.051, 0.054], [-0.012, 0.045, 0.046]],
        [[0.016, 0.09, 0.066], [0.019, 0.07, 0.089], [0.005, 0.049, 0.081],
         [-0.006, 0.047, 0.054], [-0.011, 0.044, 0.05]],
    ]
)

HAND_KEYPOINTS: np.ndarray = np.concatenate([_PALM_CORNERS, _FLANGE_RIM, _OPEN_FINGERTIPS])
"""(K, 3) points on the outline of the palm, the arm's flange and the open fingers (palm frame)."""


def thumb_tip(thumb_rotation: np.ndarray, thumb_flexion: np.ndarray) -> np.ndarray:
    """(B,) thumb_q1 and thumb_q2 -> (B, 3) thumb point furthest in front of the palm (palm
    frame), bilinear in the measured grid."""
    a = np.clip(-np.asarray(thumb_rotation, dtype=np.float64), 0.0, -_THUMB_Q1[-1]) / -_THUMB_Q1[1]
    b = np.clip(np.asarray(thumb_flexion, dtype=np.float64), 0.0, _THUMB_Q2[-1]) / _THUMB_Q2[1]
    i0 = np.minimum(np.floor(a).astype(int), len(_THUMB_Q1) - 2)
    j0 = np.minimum(np.floor(b).astype(int), len(_THUMB_Q2) - 2)
    u, v = (a - i0)[..., None], (b - j0)[..., None]
    t = _THUMB_TIPS
    return (
        (1 - u) * (1 - v) * t[i0, j0] + u * (1 - v) * t[i0 + 1, j0]
        + (1 - u) * v * t[i0, j0 + 1] + u * v * t[i0 + 1, j0 + 1]
    )


def keypoints_in_base(wrists: np.ndarray, thumb_q: np.ndarray) -> np.ndarray:
    """(B, 4, 4) palm poses and (B, 2) thumb (rotation, flexion) -> (B, K + 1, 3) hand keypoints
    in the robot base frame."""
    wrists = np.asarray(wrists, dtype=np.float64)
    thumb_q = np.broadcast_to(np.asarray(thumb_q, dtype=np.float64), (len(wrists), 2))
    thumb = thumb_tip(thumb_q[:, 0], thumb_q[:, 1])
    local = np.concatenate(
        [np.broadcast_to(HAND_KEYPOINTS, (len(wrists),) + HAND_KEYPOINTS.shape), thumb[:, None]], 1
    )
    return np.matmul(local, np.swapaxes(wrists[:, :3, :3], 1, 2)) + wrists[:, None, :3, 3]


def palm_frame_coordinates(cloud: np.ndarray, wrists: np.ndarray) -> np.ndarray:
    """(K, 3, N): coordinate a of base-frame point n (`cloud`, (N, 3)) in the palm frame of each
    (K, 4, 4) palm pose `wrists`, that is R_k^T (p_n - t_k), axis-major.

    Coordinate a of point n in frame k is p_n . R_k[:, a] minus t_k . R_k[:, a], so all K*3 palm
    axes stacked make one (3K, 3) x (3, N) BLAS product: ~5x faster than a batched (K, N, 3) x
    (K, 3, 3) matmul of small matrices, which once was ~40 % of a grasp proposal (as einsum).
    Axis-major, each axis's (K, N) slab is what a box test compares, without the strided
    (K, N, 3) comparisons that cost ~1.3 ms of a ~10 ms proposal."""
    cloud = np.asarray(cloud, dtype=np.float64)
    wrists = np.asarray(wrists, dtype=np.float64)
    rotations = wrists[:, :3, :3]
    axes = rotations.transpose(0, 2, 1).reshape(3 * len(wrists), 3)  # row 3k + a: R_k[:, a]
    offsets = np.einsum("ki,kia->ka", wrists[:, :3, 3], rotations)
    return (axes @ cloud.T).reshape(len(wrists), 3, len(cloud)) - offsets[:, :, None]
