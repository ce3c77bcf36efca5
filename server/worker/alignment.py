"""Tracking frame -> robot base frame alignment per device convention (cheap: numpy only).

The server process announces these in ``welcome`` and ``device`` events without importing the
IK stack; the worker's `TeleopMapper` uses the same table.
"""

from __future__ import annotations

import numpy as np

from protocol import Alignment
from sim.teleop.clutch import OPENXR_TO_ROBOT

FRAME_ALIGNMENTS: dict[str, np.ndarray] = {
    "y_up": OPENXR_TO_ROBOT,  # OpenXR/WebXR: +y up, -z forward, operator behind the robot
    "z_up": np.eye(3),  # robotics convention, +x forward: already the base frame's axes
}


def alignment_message(frame: str, scale: float = 1.0) -> Alignment:
    """How motion in `frame` maps to the robot base frame: ``delta_base = scale * R @ delta``."""
    return Alignment(rotation=[float(v) for v in FRAME_ALIGNMENTS[frame].reshape(-1)], scale=scale)
