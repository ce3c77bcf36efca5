"""Soft switch labels, exactly as Neural Teleop (Sec. III-C) defines them.

The frame where the operator switched gets 1.0; the label falls linearly to 0.5 at ±10 frames
and on to 0.0 at ±25 frames, and is 0.0 beyond. Training with BCE on these targets teaches a
probability that rises smoothly towards the right moment instead of a one-frame spike, which a
per-frame model could never hit exactly.
"""

from __future__ import annotations

import numpy as np

from policies.errors import PolicyInputError

PEAK_LABEL = 1.0
INNER_WINDOW = 10  # frames from the switch frame where the label reaches 0.5
INNER_LABEL = 0.5
OUTER_WINDOW = 25  # frames from the switch frame where the label reaches 0.0


def soft_label(offset: int | np.ndarray) -> np.ndarray:
    """Label of a frame `offset` frames away from the switch frame (either sign)."""
    d = np.abs(np.asarray(offset, dtype=np.float64))
    inner = PEAK_LABEL - (PEAK_LABEL - INNER_LABEL) * d / INNER_WINDOW
    outer = INNER_LABEL * (OUTER_WINDOW - d) / (OUTER_WINDOW - INNER_WINDOW)
    return np.where(d <= INNER_WINDOW, inner, np.clip(outer, 0.0, None))


def soft_switch_labels(n_frames: int, switch_frame: int) -> np.ndarray:
    """(n_frames,) float32 soft labels for an episode whose switch happened at `switch_frame`."""
    if n_frames <= 0:
        raise PolicyInputError(f"n_frames must be positive, got {n_frames}")
    if not 0 <= switch_frame < n_frames:
        raise PolicyInputError(f"switch_frame {switch_frame} outside [0, {n_frames})")
    return soft_label(np.arange(n_frames) - switch_frame).astype(np.float32)
