"""The shipped hand policy loads for its robot and closes a free hand."""

from __future__ import annotations

import numpy as np

from policies.hand.checkpoint import default_hand_path, load_hand_policy
from policies.hand.learned import LearnedHandPolicy
from tests.policies.hand.sensing import reading


def test_the_shipped_hand_policy_is_for_the_ability_hand_and_says_what_it_learnt_from() -> None:
    model, checkpoint = load_hand_policy()
    assert model.robot == "xarm7_ability" and checkpoint.version.startswith("hand-")
    assert set(checkpoint.metadata["data"]) == {"force-controller", "operator"}
    assert checkpoint.metadata["held_out_rms_rad"]["all"] < 0.1
    assert default_hand_path().stat().st_size < 1_000_000  # small enough to ship in git


def test_the_shipped_hand_policy_closes_free_fingers_and_stays_in_limits() -> None:
    policy = LearnedHandPolicy.load()
    open_hand = np.array([-1.8, 0.3, 0.3, 0.3, 0.3, 0.0])
    policy.reset(open_hand)
    policy.grasp()
    q = open_hand.copy()
    for _ in range(10):
        targets = policy.step(reading(q, qd=np.ones(6))).targets
        assert np.all(np.isfinite(targets))
        assert np.all(targets >= policy.spec.hand_lower) and np.all(
            targets <= policy.spec.hand_upper)
        q = targets
    assert np.all(q[1:5] > open_hand[1:5] + 0.1)  # the fingers closed in free air
