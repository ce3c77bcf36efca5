"""Minimum-jerk reaching (Flash & Hogan 1985): the smooth, bell-shaped speed profile of human
point-to-point arm movements, plus a Fitts'-law movement time.

A reach from ``x0`` to ``x1`` in time ``T`` that minimises the integral of squared jerk follows
``x(t) = x0 + (x1 - x0) s(t/T)`` with ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``: zero velocity and
acceleration at both ends, peak speed ``1.875 |x1 - x0| / T`` at mid-time. Orientation follows
the same profile along the shortest rotation (slerp by ``s``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from protocol.rotations import InvalidRotation, check_rotation, rotation_vector, slerp

PEAK_SPEED_FACTOR = 1.875  # max of ds/dtau


def min_jerk_fraction(tau: float) -> float:
    """``s(tau)``: the normalised position, clamped to [0, 1] outside the movement."""
    t = min(1.0, max(0.0, tau))
    return t * t * t * (10.0 + t * (-15.0 + 6.0 * t))


def min_jerk_rate(tau: float) -> float:
    """``ds/dtau``: the normalised speed (zero outside the movement)."""
    if tau <= 0.0 or tau >= 1.0:
        return 0.0
    return 30.0 * tau * tau * (1.0 - tau) * (1.0 - tau)


def min_jerk_acceleration(tau: float) -> float:
    """``d2s/dtau2``."""
    if tau <= 0.0 or tau >= 1.0:
        return 0.0
    return 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)


def fitts_duration(distance: float, target_width: float, a_s: float, b_s: float) -> float:
    """Movement time ``a + b log2(2D / W)`` (Fitts 1954, Shannon form ``log2(D/W + 1)``).

    ``a_s``/``b_s`` are the operator's intercept and slope in seconds (per bit): a skill preset.
    """
    if target_width <= 0 or distance < 0:
        raise SimOperatorError("Fitts' law needs distance >= 0 and target width > 0")
    return a_s + b_s * math.log2(distance / target_width + 1.0)


@dataclass(frozen=True)
class MinJerkReach:
    """A minimum-jerk movement of a pose (position + rotation matrix) over ``duration`` s."""

    start_position: np.ndarray
    end_position: np.ndarray
    start_rotation: np.ndarray
    end_rotation: np.ndarray
    duration: float

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise SimOperatorError(f"a reach needs a positive duration, got {self.duration}")
        for name in ("start_position", "end_position"):
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise SimOperatorError(f"{name} must be a finite 3-vector")
            object.__setattr__(self, name, value)
        for name in ("start_rotation", "end_rotation"):
            try:
                object.__setattr__(self, name, check_rotation(getattr(self, name)))
            except InvalidRotation as exc:
                raise SimOperatorError(f"reach {name}: {exc}") from None

    def position(self, t: float) -> np.ndarray:
        s = min_jerk_fraction(t / self.duration)
        return self.start_position + (self.end_position - self.start_position) * s

    def velocity(self, t: float) -> np.ndarray:
        rate = min_jerk_rate(t / self.duration) / self.duration
        return (self.end_position - self.start_position) * rate

    def rotation(self, t: float) -> np.ndarray:
        return slerp(self.start_rotation, self.end_rotation, min_jerk_fraction(t / self.duration))

    def angular_speed(self, t: float) -> float:
        angle = float(np.linalg.norm(rotation_vector(self.start_rotation.T @ self.end_rotation)))
        return angle * min_jerk_rate(t / self.duration) / self.duration

    def done(self, t: float) -> bool:
        return t >= self.duration
