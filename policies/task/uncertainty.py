"""The task policy's uncertainty: how much its ensemble members disagree on the next action.

Each member predicts the next action in the outputs' standard units (each joint's motion divided
by its spread in the training data), so joints with large and small ranges count alike and the
figure has no unit. The disagreement of a step is the members' standard deviation per joint,
averaged over the joints: 0 when every member proposes the same action, about 1 when they
disagree by as much as the demonstrations vary. A mode's detector thresholds this number (the
autonomy mode picks its threshold from an intervention budget on held-out episodes).

Why an ensemble of whole members (K small networks, not K heads on one trunk): heads that share
a trunk share its errors, and disagree little exactly where the trunk has seen nothing like the
input; independent members trained from different initialisations on bootstrap resamples of the
demonstrations are the standard deep-ensemble estimate (Lakshminarayanan et al., 2017).
"""

from __future__ import annotations

import numpy as np

from policies.errors import PolicyInputError


def disagreement(standardised: np.ndarray) -> np.ndarray:
    """(B,) for (K, B, A) member predictions in standard units (K >= 2; one member: zeros)."""
    values = np.asarray(standardised, dtype=np.float64)
    if values.ndim != 3:
        raise PolicyInputError(f"expected (members, batch, action) predictions, got "
                               f"{values.shape}")
    if values.shape[0] < 2:
        return np.zeros(values.shape[1])
    return values.std(axis=0, ddof=1).mean(axis=-1)
