"""Operator gestures the assisted modes listen to while a policy holds authority.

`ReleaseDetector`: after a successful grasp the hand keeps the policy's posture until the
operator *opens*. Opening is an edge, not a level: an operator who approached with the trigger
released (the usual case in ``assist-*``) would otherwise drop the object at once. So the hand
is released when the operator's closure has been above `close_above` since the hand-back and
then falls below `open_below` (press, then let go), or on a ``hand_back`` intent.

`MotionTakeover`: while the grasp policy drives, moving the *clutched* device more than
`threshold_m` (device metres, before scaling) from where it was when the clutch engaged takes
control back (``takeover:motion``). An unclutched device can wander freely.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RELEASE_CLOSE_ABOVE = 0.6
RELEASE_OPEN_BELOW = 0.3
TAKEOVER_MOTION_M = 0.05


@dataclass
class ReleaseDetector:
    close_above: float = RELEASE_CLOSE_ABOVE
    open_below: float = RELEASE_OPEN_BELOW
    _armed: bool = False

    def reset(self) -> None:
        self._armed = False

    def update(self, closure: float) -> bool:
        """Feed the operator's hand closure (0 open .. 1 closed); True when released."""
        if closure > self.close_above:
            self._armed = True
        elif self._armed and closure < self.open_below:
            self._armed = False
            return True
        return False


@dataclass
class MotionTakeover:
    threshold_m: float = TAKEOVER_MOTION_M
    _anchor: np.ndarray | None = None

    def reset(self) -> None:
        self._anchor = None

    def update(self, device_position: np.ndarray, clutched: bool) -> bool:
        """Feed the device position and whether the operator holds the clutch; True = take over."""
        if not clutched:
            self._anchor = None
            return False
        position = np.asarray(device_position, dtype=np.float64)
        if self._anchor is None:
            self._anchor = position.copy()
            return False
        return bool(np.linalg.norm(position - self._anchor) > self.threshold_m)
