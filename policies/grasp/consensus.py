"""How many of the CVAE's samples agree with each one: a sample's neighbours.

A grasp drawn from a dense region of the CVAE's distribution, one that many other samples land
near, sits in a basin of grasps that work; an isolated sample is more often an outlier of the
decoder. On held-out shared trials (seeds 48-63, 558 trials, docs/benchmarks-history.md
"Grasp policy (Table II)") the chosen grasp's neighbour count predicted its lift better than the
scorer's rating (AUC 0.63 against 0.59): chosen grasps with 0-3 neighbours lifted 88 %, those
with more 94-96 %.
"""

from __future__ import annotations

import numpy as np


def neighbour_counts(wrists: np.ndarray, radius_m: float, max_angle_rad: float) -> np.ndarray:
    """(K,) for (K, 4, 4) wrist poses: how many *other* samples lie within `radius_m` of each
    one's position and `max_angle_rad` of its orientation."""
    wrists = np.asarray(wrists, dtype=np.float64)
    positions = wrists[:, :3, 3]
    # |a - b|^2 = |a|^2 + |b|^2 - 2 a.b: one matrix product instead of a (K, K, 3) difference.
    lengths = np.einsum("ki,ki->k", positions, positions)
    squared = lengths[:, None] + lengths[None, :] - 2.0 * positions @ positions.T
    near = squared < radius_m * radius_m
    # trace(Ri^T Rj) = sum of the elementwise product: one matrix product for all pairs.
    flat = wrists[:, :3, :3].reshape(len(wrists), 9)
    cos_angle = (flat @ flat.T - 1.0) / 2.0
    near &= cos_angle > np.cos(max_angle_rad)
    return near.sum(axis=1) - 1  # not oneself
