"""Fixed-size point clouds from what the workcell's camera sees.

`Workcell.object_points(n)` returns points with a visibility mask (points the camera cannot see
are invalid). Networks need a fixed N, so we resample the visible points to N with replacement;
resampling is seeded so that a replayed episode gives the same input.
"""

from __future__ import annotations

import numpy as np

from policies.errors import PolicyInputError


def fixed_size_cloud(
    points: np.ndarray,
    n: int,
    mask: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """(n, 3) float32 resampled from the visible rows of `points` (M, 3).

    Raises `PolicyInputError` when no finite visible point is left.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise PolicyInputError(f"points must be (M, 3), got {points.shape}")
    keep = np.all(np.isfinite(points), axis=1)
    if mask is not None:
        mask = np.asarray(mask, dtype=bool).reshape(-1)
        if mask.shape[0] != points.shape[0]:
            raise PolicyInputError(f"mask has {mask.shape[0]} entries for {points.shape[0]} points")
        keep &= mask
    visible = points[keep]
    if visible.shape[0] == 0:
        raise PolicyInputError("no visible object point to build a cloud from")
    if visible.shape[0] == n:
        return visible.astype(np.float32)
    rng = rng if rng is not None else np.random.default_rng(0)
    index = rng.choice(visible.shape[0], size=n, replace=visible.shape[0] < n)
    return visible[index].astype(np.float32)
