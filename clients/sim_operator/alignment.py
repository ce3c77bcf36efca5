"""Inverting the server's tracking -> robot mapping, as an operator learns it by watching.

The server announces ``Welcome.alignment``: ``delta_base = scale * R @ delta_tracking`` for
translation, and (``docs/protocol.md``, ``sim.teleop.clutch``) the hand's *world-frame* rotation
increment conjugated into the base frame for rotation:

    p_e = p_e0 + s R (p_c - p_c0)
    R_e = R (R_c R_c0^T) R^T R_e0

A human sees the robot move and, within a few seconds, knows which way to move their hand to
make the robot go where they want. :class:`TrackingAlignment` is that knowledge, exactly: the
device pose that makes the server's target equal a desired end-effector pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from protocol import Alignment
from protocol.rotations import InvalidRotation, check_rotation


@dataclass(frozen=True)
class TrackingAlignment:
    rotation: np.ndarray
    """Tracking frame -> robot base frame."""
    scale: float

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "rotation", check_rotation(self.rotation))
        except InvalidRotation as exc:
            raise SimOperatorError(f"alignment rotation: {exc}") from None
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise SimOperatorError(f"alignment scale must be > 0, got {self.scale}")

    @classmethod
    def from_welcome(cls, alignment: Alignment) -> TrackingAlignment:
        return cls(np.asarray(alignment.rotation, dtype=np.float64).reshape(3, 3), alignment.scale)

    # -- the server's forward mapping (what the robot will do) ------------------------------
    def base_translation(self, delta_tracking: np.ndarray) -> np.ndarray:
        return self.scale * self.rotation @ np.asarray(delta_tracking, dtype=np.float64)

    def base_rotation(self, delta_tracking: np.ndarray) -> np.ndarray:
        """World-frame rotation increment of the hand (tracking) -> of the end effector (base)."""
        return self.rotation @ delta_tracking @ self.rotation.T

    # -- its inverse (what the operator must do) -------------------------------------------
    def tracking_translation(self, delta_base: np.ndarray) -> np.ndarray:
        return self.rotation.T @ np.asarray(delta_base, dtype=np.float64) / self.scale

    def tracking_rotation(self, delta_base: np.ndarray) -> np.ndarray:
        return self.rotation.T @ delta_base @ self.rotation

    def device_pose_for(
        self,
        ee_target_position: np.ndarray,
        ee_target_rotation: np.ndarray,
        *,
        ee_engage_position: np.ndarray,
        ee_engage_rotation: np.ndarray,
        device_engage_position: np.ndarray,
        device_engage_rotation: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Device (position, rotation) in the tracking frame that yields the given EE target,
        for a clutch engaged with the device at ``device_engage_*`` and the EE at
        ``ee_engage_*``."""
        position = device_engage_position + self.tracking_translation(
            np.asarray(ee_target_position) - np.asarray(ee_engage_position))
        increment = self.tracking_rotation(ee_target_rotation @ np.asarray(ee_engage_rotation).T)
        return position, increment @ device_engage_rotation
