"""Hand readings built in numpy, for policy tests that need no simulator."""

from __future__ import annotations

import numpy as np

from sim.contact_forces import FingertipForces
from sim.hand_sensing import HandSensing
from sim.robots.fingertips import fingertips

HAND = fingertips("xarm7_ability")
N_JOINTS, N_EFFORTS, N_FINGERS = 6, 10, 5


def reading(q: np.ndarray | None = None, forces: np.ndarray | None = None,
            qd: np.ndarray | None = None, valid: bool = True,
            reason: str | None = None) -> HandSensing:
    """A reading with joints `q`, speeds `qd` and fingertip force magnitudes `forces` (N)."""
    q = np.zeros(N_JOINTS) if q is None else np.asarray(q, dtype=np.float64)
    qd = np.zeros(N_JOINTS) if qd is None else np.asarray(qd, dtype=np.float64)
    f = np.zeros(N_FINGERS) if forces is None else np.asarray(forces, dtype=np.float64)
    vectors = np.zeros((N_FINGERS, 3))
    vectors[:, 0] = f
    tips = FingertipForces(HAND.tip_links, vectors, valid, reason)
    return HandSensing(q, qd, np.zeros(N_EFFORTS), tips)
