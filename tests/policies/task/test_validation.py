"""`validate`: NaN and out-of-range actions are refused with a reason; clipped ones pass."""

from __future__ import annotations

import numpy as np

from policies.task.validation import LIMIT_TOLERANCE, invalid_reason
from tests.policies.task.tiny_data import SPEC


def test_a_valid_action_passes_and_a_clipped_one_too() -> None:
    assert invalid_reason(SPEC.rest_action, SPEC) is None
    clipped = np.clip(SPEC.rest_action + 10.0, SPEC.action_lower, SPEC.action_upper)
    assert invalid_reason(clipped, SPEC) is None
    assert invalid_reason(SPEC.action_upper + LIMIT_TOLERANCE / 2, SPEC) is None


def test_nan_out_of_range_wrong_shape_and_jumps_are_refused() -> None:
    nan = SPEC.rest_action.copy()
    nan[8] = np.nan
    assert "non-finite target for index_q1" in str(invalid_reason(nan, SPEC))
    far = SPEC.rest_action.copy()
    far[0] = SPEC.action_upper[0] + 0.1
    assert "joint1 target" in str(invalid_reason(far, SPEC))
    assert "shape" in str(invalid_reason(np.zeros(12), SPEC))
    assert "not numeric" in str(invalid_reason(np.array(["a"] * 13), SPEC))
    jump = SPEC.rest_action.copy()
    jump[3] += 0.6
    assert invalid_reason(jump, SPEC) is None  # within the limits, no current joints given
    assert "joint4 would jump" in str(invalid_reason(jump, SPEC, np.asarray(SPEC.rest_arm_q)))
