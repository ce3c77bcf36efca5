"""Minimum-jerk profile: boundary conditions, peak speed, and derivatives by finite differences."""

import math

import numpy as np
import pytest

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.min_jerk import (
    PEAK_SPEED_FACTOR,
    MinJerkReach,
    fitts_duration,
    min_jerk_acceleration,
    min_jerk_fraction,
    min_jerk_rate,
)
from protocol.rotations import angle_between, axis_angle_to_matrix


def test_profile_starts_and_ends_at_rest() -> None:
    assert min_jerk_fraction(0.0) == 0.0 and min_jerk_fraction(1.0) == 1.0
    for tau in (0.0, 1.0):
        assert min_jerk_rate(tau) == 0.0
        assert min_jerk_acceleration(tau) == 0.0
    # Clamped outside the movement: the hand stays where it arrived.
    assert min_jerk_fraction(-0.5) == 0.0 and min_jerk_fraction(1.7) == 1.0


def test_profile_is_symmetric_and_peaks_mid_way() -> None:
    taus = np.linspace(0.0, 1.0, 1001)
    rates = np.array([min_jerk_rate(t) for t in taus])
    assert taus[rates.argmax()] == pytest.approx(0.5, abs=1e-3)
    assert rates.max() == pytest.approx(PEAK_SPEED_FACTOR, rel=1e-6)
    for tau in (0.1, 0.3, 0.45):
        assert min_jerk_fraction(tau) + min_jerk_fraction(1 - tau) == pytest.approx(1.0)


@pytest.mark.parametrize("tau", [0.05, 0.2, 0.5, 0.77, 0.93])
def test_derivatives_match_finite_differences(tau: float) -> None:
    h = 1e-6
    rate_fd = (min_jerk_fraction(tau + h) - min_jerk_fraction(tau - h)) / (2 * h)
    acc_fd = (min_jerk_rate(tau + h) - min_jerk_rate(tau - h)) / (2 * h)
    assert min_jerk_rate(tau) == pytest.approx(rate_fd, rel=1e-6)
    assert min_jerk_acceleration(tau) == pytest.approx(acc_fd, rel=1e-5, abs=1e-6)


def test_jerk_is_the_minimum_jerk_polynomial() -> None:
    # s''' = 60 - 360 tau + 360 tau^2: check numerically from the acceleration.
    h = 1e-5
    for tau in (0.1, 0.5, 0.9):
        jerk = (min_jerk_acceleration(tau + h) - min_jerk_acceleration(tau - h)) / (2 * h)
        assert jerk == pytest.approx(60 - 360 * tau + 360 * tau * tau, rel=1e-4)


def test_reach_moves_position_and_rotation_together() -> None:
    start, end = np.array([0.1, 0.0, 0.3]), np.array([0.4, -0.2, 0.1])
    r0 = np.eye(3)
    r1 = axis_angle_to_matrix([0, 0, 1], math.pi / 2)
    reach = MinJerkReach(start, end, r0, r1, duration=2.0)
    assert np.allclose(reach.position(0.0), start) and np.allclose(reach.position(2.0), end)
    assert np.allclose(reach.position(1.0), (start + end) / 2)
    assert angle_between(reach.rotation(1.0), r0) == pytest.approx(math.pi / 4, abs=1e-9)
    assert angle_between(reach.rotation(2.0), r1) == pytest.approx(0.0, abs=1e-9)
    # Velocity agrees with differentiating the position.
    h = 1e-6
    fd = (reach.position(0.7 + h) - reach.position(0.7 - h)) / (2 * h)
    assert np.allclose(reach.velocity(0.7), fd, atol=1e-6)
    peak = np.linalg.norm(reach.velocity(1.0))
    assert peak == pytest.approx(PEAK_SPEED_FACTOR * np.linalg.norm(end - start) / 2.0)
    assert reach.done(2.0) and not reach.done(1.99)


def test_reach_rejects_bad_input() -> None:
    with pytest.raises(SimOperatorError):
        MinJerkReach(np.zeros(3), np.ones(3), np.eye(3), np.eye(3), duration=0.0)
    with pytest.raises(SimOperatorError):
        MinJerkReach(np.zeros(2), np.ones(3), np.eye(3), np.eye(3), duration=1.0)
    with pytest.raises(SimOperatorError):
        MinJerkReach(np.zeros(3), np.ones(3), 2 * np.eye(3), np.eye(3), duration=1.0)


def test_fitts_law_grows_with_difficulty() -> None:
    easy = fitts_duration(0.1, 0.04, 0.3, 0.15)
    hard = fitts_duration(0.4, 0.01, 0.3, 0.15)
    assert easy == pytest.approx(0.3 + 0.15 * math.log2(0.1 / 0.04 + 1))
    assert hard > easy
    assert fitts_duration(0.0, 0.02, 0.3, 0.15) == pytest.approx(0.3)
    with pytest.raises(SimOperatorError):
        fitts_duration(0.1, 0.0, 0.3, 0.15)
