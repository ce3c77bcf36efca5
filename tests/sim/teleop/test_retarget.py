"""HandRetargeter: open/closed hands -> open/closed fingers; numpy objective ==
dex-retargeting's."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from sim.teleop.errors import InvalidJointsError, InvalidKeypointsError, TeleopError
from sim.teleop.retarget import HandRetargeter, RetargetConfig
from sim.teleop.synthetic_hand import synthetic_hand

FINGERS = ("index_q1", "middle_q1", "ring_q1", "pinky_q1")


@pytest.fixture(scope="module")
def unfiltered() -> HandRetargeter:
    return HandRetargeter(RetargetConfig(low_pass_alpha=1.0))


def _finger(q: np.ndarray, retargeter: HandRetargeter, name: str) -> float:
    return float(q[retargeter.joint_names.index(name)])


def _random_rigid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, :3] = pin.exp3(rng.normal(size=3))
    pose[:3, 3] = rng.uniform(-1.0, 1.0, size=3)
    return pose


def _moved(points: np.ndarray, pose: np.ndarray) -> np.ndarray:
    return points @ pose[:3, :3].T + pose[:3, 3]


def test_action_order_is_the_robot_spec_hand_order(unfiltered: HandRetargeter) -> None:
    assert unfiltered.joint_names == (
        "thumb_q1", "index_q1", "middle_q1", "ring_q1", "pinky_q1", "thumb_q2"
    )


def test_open_hand_opens_and_closed_hand_closes_the_fingers(unfiltered: HandRetargeter) -> None:
    unfiltered.reset()
    open_q = unfiltered.retarget(synthetic_hand(0.0))
    unfiltered.reset()
    closed_q = unfiltered.retarget(synthetic_hand(1.0))
    span = unfiltered.upper - unfiltered.lower
    for name in FINGERS:
        i = unfiltered.joint_names.index(name)
        assert (open_q[i] - unfiltered.lower[i]) / span[i] < 0.15, (name, open_q[i])
        assert (closed_q[i] - unfiltered.lower[i]) / span[i] > 0.6, (name, closed_q[i])
    # Opposition: thumb_q1 rotates the thumb towards the palm (negative values on this hand).
    assert _finger(closed_q, unfiltered, "thumb_q1") < _finger(open_q, unfiltered, "thumb_q1") - 0.5


def test_half_closed_hand_lies_between(unfiltered: HandRetargeter) -> None:
    results = []
    for closure in (0.0, 0.5, 1.0):
        unfiltered.reset()
        results.append(np.mean([_finger(unfiltered.retarget(synthetic_hand(closure)), unfiltered, n)
                                for n in FINGERS]))
    assert results[0] < results[1] < results[2]


def test_result_does_not_depend_on_the_keypoint_frame(unfiltered: HandRetargeter) -> None:
    unfiltered.reset()
    reference = unfiltered.retarget(synthetic_hand(0.7))
    unfiltered.reset()
    moved = unfiltered.retarget(_moved(synthetic_hand(0.7), _random_rigid(3)))
    np.testing.assert_allclose(moved, reference, atol=2e-3)


def test_left_hand_drives_the_robot_hand_as_its_mirror(unfiltered: HandRetargeter) -> None:
    unfiltered.reset()
    right = unfiltered.retarget(synthetic_hand(0.8, "right"))
    unfiltered.reset()
    left = unfiltered.retarget(_moved(synthetic_hand(0.8, "left"), _random_rigid(5)), "left")
    np.testing.assert_allclose(left, right, atol=2e-3)


def test_low_pass_filter_and_reset_seed() -> None:
    retargeter = HandRetargeter(RetargetConfig(low_pass_alpha=0.3))
    open_hand = np.zeros(len(retargeter.joint_names))
    retargeter.reset(open_hand)
    closed = synthetic_hand(1.0)
    first = retargeter.retarget(closed)
    i = retargeter.joint_names.index("index_q1")
    # One call moves only part of the way from the seeded (open) state.
    settled = HandRetargeter(RetargetConfig(low_pass_alpha=1.0)).retarget(closed)
    assert 0.0 < first[i] < 0.5 * settled[i]
    outputs = [retargeter.retarget(closed)[i] for _ in range(30)]
    assert np.all(np.diff(outputs) >= -1e-6)  # converges monotonically, no overshoot
    assert outputs[-1] > 1.2


def test_outputs_stay_within_joint_limits(unfiltered: HandRetargeter) -> None:
    rng = np.random.default_rng(0)
    unfiltered.reset()
    for _ in range(10):
        q = unfiltered.retarget(synthetic_hand(rng.uniform()) + rng.normal(0.0, 0.01, (21, 3)))
        assert np.all(q >= unfiltered.lower) and np.all(q <= unfiltered.upper)


def test_numpy_objective_matches_dex_retargetings_torch_objective() -> None:
    numpy_retargeter = HandRetargeter(RetargetConfig(objective="numpy"))
    torch_retargeter = HandRetargeter(RetargetConfig(objective="torch"))
    ours = numpy_retargeter._retargeting.optimizer
    theirs = torch_retargeter._retargeting.optimizer
    points = synthetic_hand(0.4)
    indices = np.asarray(ours.target_link_human_indices)
    vectors = (points[indices[1]] - points[indices[0]]).astype(np.float32)
    last = np.full(ours.opt_dof, 0.3, dtype=np.float32)
    fixed = np.zeros(0, dtype=np.float32)
    f_ours = ours.get_objective_function(vectors, fixed, last)
    f_theirs = theirs.get_objective_function(vectors, fixed, last)
    rng = np.random.default_rng(1)
    limits = numpy_retargeter._retargeting.joint_limits
    for _ in range(5):
        x = rng.uniform(limits[:, 0], limits[:, 1])
        grad_ours, grad_theirs = np.zeros_like(x), np.zeros_like(x)
        value_ours, value_theirs = f_ours(x, grad_ours), f_theirs(x, grad_theirs)
        smoothness = ours.norm_delta * float((x - last) @ (x - last))
        assert value_ours - smoothness == pytest.approx(value_theirs, rel=1e-5, abs=1e-9)
        np.testing.assert_allclose(grad_ours, grad_theirs, rtol=1e-4, atol=1e-7)


def test_errors() -> None:
    with pytest.raises(TeleopError, match="trigger"):
        HandRetargeter(robot="panda")
    retargeter = HandRetargeter()
    with pytest.raises(InvalidKeypointsError):
        retargeter.retarget(np.zeros((20, 3)))
    with pytest.raises(InvalidKeypointsError):
        retargeter.retarget(np.zeros((21, 3)))  # degenerate: all points coincide
    with pytest.raises(InvalidJointsError):
        retargeter.reset(np.zeros(5))
    with pytest.raises(TeleopError):
        RetargetConfig(low_pass_alpha=0.0)
