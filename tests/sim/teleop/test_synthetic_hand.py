"""The synthetic hand keeps its bone lengths while it closes, and refuses bad parameters."""

from __future__ import annotations

import numpy as np
import pytest

from sim.teleop.errors import InvalidKeypointsError
from sim.teleop.hand_keypoints import FINGERTIPS, WRIST
from sim.teleop.synthetic_hand import synthetic_hand

BONES = [(1, 2), (2, 3), (3, 4)] + [(b + k, b + k + 1) for b in (5, 9, 13, 17) for k in range(3)]


def _bone_lengths(points: np.ndarray) -> np.ndarray:
    return np.array([np.linalg.norm(points[a] - points[b]) for a, b in BONES])


def test_bones_keep_their_length_and_fingertips_come_in() -> None:
    lengths = [_bone_lengths(synthetic_hand(c)) for c in np.linspace(0.0, 1.0, 11)]
    np.testing.assert_allclose(lengths, np.tile(lengths[0], (11, 1)), atol=1e-12)
    open_hand, fist = synthetic_hand(0.0), synthetic_hand(1.0)
    fingers = list(FINGERTIPS[1:])
    reach_open = np.linalg.norm(open_hand[fingers] - open_hand[WRIST], axis=1)
    reach_fist = np.linalg.norm(fist[fingers] - fist[WRIST], axis=1)
    assert np.all(reach_fist < reach_open - 0.08)
    thumb = FINGERTIPS[0]
    assert fist[thumb, 0] > open_hand[thumb, 0] + 0.03  # the thumb swings in front of the palm


def test_left_hand_is_the_mirror_image() -> None:
    right, left = synthetic_hand(0.3, "right"), synthetic_hand(0.3, "left")
    np.testing.assert_allclose(left * (1.0, -1.0, 1.0), right)


def test_bad_parameters() -> None:
    with pytest.raises(InvalidKeypointsError):
        synthetic_hand(1.5)
    with pytest.raises(InvalidKeypointsError):
        synthetic_hand(0.5, "middle")  # type: ignore[arg-type]
