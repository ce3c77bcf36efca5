"""A parametric human hand: 21 keypoints for a closure in [0, 1] (open flat hand -> fist).

Used where no tracker is at hand: retargeting tests, the module benchmark, demos. Dimensions are
those of an adult hand (wrist to middle fingertip ~19 cm). Keypoints are returned in the hand
frame of `sim.teleop.hand_keypoints` (x out of the palm, z along the fingers, y = z × x).
"""

from __future__ import annotations

import numpy as np

from sim.teleop.errors import InvalidKeypointsError
from sim.teleop.hand_keypoints import NUM_KEYPOINTS, Handedness

# (MCP position in the hand frame, phalanx lengths proximal/middle/distal) for a right hand.
_FINGERS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.0, 0.025, 0.090), (0.045, 0.026, 0.022)),  # index
    ((0.0, 0.003, 0.092), (0.050, 0.030, 0.024)),  # middle
    ((0.0, -0.018, 0.087), (0.046, 0.028, 0.023)),  # ring
    ((0.0, -0.036, 0.078), (0.036, 0.021, 0.020)),  # pinky
)
# Full-fist joint flexion (MCP, PIP, DIP), radians: the fingertips end up near the palm.
_FIST_FLEXION = np.deg2rad((85.0, 100.0, 60.0))

_THUMB_CMC = np.array([0.012, 0.020, 0.030])
_THUMB_BONES = (0.045, 0.032, 0.028)  # metacarpal, proximal, distal
# Bone directions for the open hand (thumb abducted in the palm plane) and for opposition
# (thumb across the palm, in front of the index and middle fingers).
_THUMB_OPEN = np.array([[0.25, 0.80, 0.55], [0.15, 0.75, 0.65], [0.10, 0.70, 0.70]])
_THUMB_CLOSED = np.array([[0.55, 0.45, 0.70], [0.75, -0.10, 0.65], [0.60, -0.60, 0.50]])


def synthetic_hand(closure: float, handedness: Handedness = "right") -> np.ndarray:
    """(21, 3) keypoints of a hand closed by `closure` (0 = open flat, 1 = fist, thumb opposed)."""
    if not (np.isfinite(closure) and 0.0 <= closure <= 1.0):
        raise InvalidKeypointsError(f"closure must be in [0, 1], got {closure}")
    points = np.zeros((NUM_KEYPOINTS, 3))
    thumb_dirs = (1.0 - closure) * _THUMB_OPEN + closure * _THUMB_CLOSED
    joint = _THUMB_CMC.copy()
    points[1] = joint
    for k, (length, direction) in enumerate(zip(_THUMB_BONES, thumb_dirs, strict=True)):
        joint = joint + length * direction / np.linalg.norm(direction)
        points[2 + k] = joint
    for f, (mcp, lengths) in enumerate(_FINGERS):
        base = 5 + 4 * f
        joint = np.asarray(mcp, dtype=np.float64)
        points[base] = joint
        angle = 0.0
        for k, (length, flexion) in enumerate(zip(lengths, _FIST_FLEXION, strict=True)):
            # Flexion turns the finger from +z towards the palm side (+x) about the y axis.
            angle += closure * flexion
            joint = joint + length * np.array([np.sin(angle), 0.0, np.cos(angle)])
            points[base + 1 + k] = joint
    if handedness == "left":
        # A left hand is the mirror image; the frame's y then points pinky-wards.
        points[:, 1] *= -1.0
    elif handedness != "right":
        raise InvalidKeypointsError(f"handedness must be 'right' or 'left', got {handedness!r}")
    return points
