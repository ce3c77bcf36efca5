"""Switch probabilities from a trained `SwitcherNet`, for whole episodes at once."""

from __future__ import annotations

import numpy as np
import torch

from policies.switcher.features import SwitcherFeatures
from policies.switcher.model import SwitcherNet


@torch.inference_mode()
def frame_probabilities(
    model: SwitcherNet, features: SwitcherFeatures, batch_size: int = 512
) -> np.ndarray:
    """(T,) switch probability of every frame in `features`."""
    model.eval()
    vectors = torch.from_numpy(np.ascontiguousarray(features.vector))
    points = (None if features.points is None
              else torch.from_numpy(np.ascontiguousarray(features.points)))
    out = []
    for start in range(0, vectors.shape[0], batch_size):
        batch_points = None if points is None else points[start : start + batch_size]
        out.append(torch.sigmoid(model(batch_points, vectors[start : start + batch_size])))
    return torch.cat(out).numpy().astype(np.float64)
