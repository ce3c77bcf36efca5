"""`HandSample`: one tracked hand as the protocol carries it, before it gets a ``seq``."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from clients.controller_bridge.calibration import PoseCalibration
from protocol.rotations import matrix_to_quaternion

Handedness = Literal["left", "right"]


@dataclass(frozen=True)
class HandSample:
    """Wrist pose in the tracking frame (``y_up``) and 21 keypoints in the wrist frame."""

    wrist_position: tuple[float, float, float]
    wrist_quaternion: tuple[float, float, float, float]
    keypoints: tuple[tuple[float, float, float], ...]
    handedness: Handedness = "right"
    pinch: float | None = None
    confidence: float = 1.0

    @classmethod
    def from_arrays(cls, wrist: np.ndarray, keypoints: np.ndarray, *,
                    handedness: Handedness = "right", pinch: float | None = None,
                    confidence: float = 1.0) -> HandSample:
        """From a 4x4 wrist pose and (21, 3) wrist-frame keypoints."""
        p = wrist[:3, 3]
        q = matrix_to_quaternion(wrist[:3, :3])
        return cls(
            wrist_position=(float(p[0]), float(p[1]), float(p[2])),
            wrist_quaternion=(float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            keypoints=tuple((float(a), float(b), float(c)) for a, b, c in keypoints),
            handedness=handedness, pinch=pinch, confidence=confidence)

    def calibrated(self, calibration: PoseCalibration) -> HandSample:
        """The same hand with the operator's calibration applied to the wrist pose (keypoints
        are in the wrist's own frame and move with it)."""
        p, q = calibration.apply(self.wrist_position, self.wrist_quaternion)
        return HandSample(wrist_position=(p[0], p[1], p[2]),
                          wrist_quaternion=(q[0], q[1], q[2], q[3]), keypoints=self.keypoints,
                          handedness=self.handedness, pinch=self.pinch,
                          confidence=self.confidence)
