"""What the learned hand policy sees at a step, as one vector, and what it predicts.

Input: the actuated finger joint angles (rad), every driven hand joint's effort (N·m, see
`sim.hand_sensing`) and each fingertip's net contact force (N), the last as ``log1p(f)``: grip
forces run from a fraction of a newton at first touch to ~200 N at the drives' limit, and the
policy must tell 0.5 N from 5 N as well as 50 N from 150 N. Output: the step's target relative
to the measured angles, ``targets - q`` (rad), the quantity eq. 1 computes; relative targets let
one network serve objects the fingers stop on at any angle.
"""

from __future__ import annotations

import numpy as np

from sim.hand_sensing import HandSensing


def feature_vector(q: np.ndarray, effort: np.ndarray, tip_forces: np.ndarray) -> np.ndarray:
    """(H + E + F,) float32 features of one step (or (T, ...) of many, stacked on the last
    axis)."""
    forces = np.log1p(np.maximum(np.asarray(tip_forces, dtype=np.float64), 0.0))
    return np.concatenate([np.asarray(q, dtype=np.float64), np.asarray(effort, dtype=np.float64),
                           forces], axis=-1).astype(np.float32)


def sensing_features(sensing: HandSensing) -> np.ndarray:
    """The features of one `HandSensing` reading."""
    return feature_vector(sensing.q, sensing.effort, sensing.tip_forces)


def feature_dim(n_joints: int, n_efforts: int, n_fingers: int) -> int:
    """Length of a feature vector."""
    return n_joints + n_efforts + n_fingers


def force_columns(n_joints: int, n_efforts: int, n_fingers: int) -> slice:
    """Where the fingertip forces sit in a feature vector."""
    start = n_joints + n_efforts
    return slice(start, start + n_fingers)
