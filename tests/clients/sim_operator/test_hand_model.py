"""Synthetic hand geometry: protocol order, rigid bones, open is flat, closed is a fist."""

import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.hand_model import SyntheticHand, bone_pairs
from protocol.hand import FINGERTIP_INDICES, NUM_HAND_KEYPOINTS

CLOSURES = np.linspace(0.0, 1.0, 11)
FINGER_TIPS = (8, 12, 16, 20)
FINGER_MCPS = (5, 9, 13, 17)


def test_shape_order_and_wrist_origin() -> None:
    points = SyntheticHand().keypoints(0.3)
    assert points.shape == (NUM_HAND_KEYPOINTS, 3)
    assert np.all(np.isfinite(points))
    assert np.allclose(points[0], 0.0)
    # Along each finger, joints get further from the wrist (open hand): MCP < PIP < DIP < tip.
    open_hand = SyntheticHand().keypoints(0.0)
    for mcp in FINGER_MCPS:
        distances = np.linalg.norm(open_hand[mcp:mcp + 4], axis=1)
        assert np.all(np.diff(distances) > 0)


def test_bone_lengths_do_not_change_with_closure() -> None:
    hand = SyntheticHand()
    reference = [np.linalg.norm(hand.keypoints(0.0)[a] - hand.keypoints(0.0)[b])
                 for a, b in bone_pairs()]
    for closure in CLOSURES:
        points = hand.keypoints(float(closure))
        lengths = [np.linalg.norm(points[a] - points[b]) for a, b in bone_pairs()]
        assert np.allclose(lengths, reference, atol=1e-12)
    assert len(bone_pairs()) == NUM_HAND_KEYPOINTS - 1  # a tree over all 21 keypoints


def test_open_hand_is_flat_and_extended() -> None:
    points = SyntheticHand().keypoints(0.0)
    # Fingers in the palm plane (x = palm normal ~ 0) and pointing along +z.
    assert np.abs(points[5:, 0]).max() < 0.01
    for tip, mcp in zip(FINGER_TIPS, FINGER_MCPS, strict=True):
        assert points[tip, 2] - points[mcp, 2] > 0.06
    # Right hand: the thumb is on +y, the little finger on -y.
    assert points[4, 1] > 0.05 and points[20, 1] < -0.03


def test_closing_curls_fingers_towards_the_palm_monotonically() -> None:
    hand = SyntheticHand()
    palm_centre = hand.keypoints(0.0)[[0, 5, 9, 13, 17]].mean(axis=0)
    previous = None
    for closure in CLOSURES:
        points = hand.keypoints(float(closure))
        spread = np.linalg.norm(points[list(FINGER_TIPS)] - palm_centre, axis=1)
        if previous is not None:
            assert np.all(spread < previous + 1e-12)
        previous = spread
    fist = hand.keypoints(1.0)
    # In a fist the fingertips are in front of the palm (+x), back near the knuckles' height.
    assert np.all(fist[list(FINGER_TIPS), 0] > 0.0)
    assert np.all(fist[list(FINGER_TIPS), 2] < fist[list(FINGER_MCPS), 2])
    # And the thumb tip crosses to the palm side, over the fingers.
    assert fist[4, 0] > 0.03
    open_hand = hand.keypoints(0.0)
    assert np.linalg.norm(fist[4] - fist[8]) < np.linalg.norm(open_hand[4] - open_hand[8])


def test_left_hand_is_the_mirror_image() -> None:
    right, left = SyntheticHand("right").keypoints(0.4), SyntheticHand("left").keypoints(0.4)
    assert np.allclose(left[:, [0, 2]], right[:, [0, 2]])
    assert np.allclose(left[:, 1], -right[:, 1])


def test_size_scales_and_bad_input_is_refused() -> None:
    assert np.allclose(SyntheticHand(size=1.2).keypoints(0.5), 1.2 * SyntheticHand().keypoints(0.5))
    assert np.allclose(SyntheticHand().keypoints(-1.0), SyntheticHand().keypoints(0.0))
    with pytest.raises(SimOperatorError):
        SyntheticHand().keypoints(float("nan"))
    with pytest.raises(SimOperatorError):
        SyntheticHand("both")
    with pytest.raises(SimOperatorError):
        SyntheticHand(size=3.0)


def test_fingertip_indices_match_the_protocol() -> None:
    points = SyntheticHand().keypoints(0.0)
    tips = np.linalg.norm(points[list(FINGERTIP_INDICES)], axis=1)
    # Fingertips are the furthest point of each chain from the wrist.
    for tip in FINGERTIP_INDICES:
        chain = range(tip - 3, tip + 1)
        assert max(chain, key=lambda i: np.linalg.norm(points[i])) == tip
    assert tips.min() > 0.09


def test_pinch_brings_thumb_and_index_tips_together() -> None:
    hand = SyntheticHand()
    distances = [np.linalg.norm(p[4] - p[8]) for p in
                 (hand.keypoints(float(c), "pinch") for c in CLOSURES)]
    assert distances[0] > 0.09  # open: the gap a pinch detector reads as open
    assert distances[-1] < 0.015  # closed: tips touching
    assert np.all(np.diff(distances) < 0)
    reference = [np.linalg.norm(hand.keypoints(0.0)[a] - hand.keypoints(0.0)[b])
                 for a, b in bone_pairs()]
    for closure in CLOSURES:
        points = hand.keypoints(float(closure), "pinch")
        assert np.allclose([np.linalg.norm(points[a] - points[b]) for a, b in bone_pairs()],
                           reference, atol=1e-9)
    with pytest.raises(SimOperatorError):
        hand.keypoints(0.5, "claw")


def test_thumb_can_oppose_while_the_fingers_stay_open() -> None:
    hand = SyntheticHand()
    preshape = hand.keypoints(0.1, "power", thumb=0.85)
    open_hand, fist = hand.keypoints(0.1), hand.keypoints(0.85)
    assert np.allclose(preshape[5:], open_hand[5:])  # fingers as in the open hand
    assert np.allclose(preshape[1:5], fist[1:5])  # thumb as in the closing hand
    lengths = [np.linalg.norm(preshape[a] - preshape[b]) for a, b in bone_pairs()]
    reference = [np.linalg.norm(open_hand[a] - open_hand[b]) for a, b in bone_pairs()]
    assert np.allclose(lengths, reference, atol=1e-12)
    with pytest.raises(SimOperatorError):
        hand.keypoints(0.1, "power", thumb=float("inf"))
