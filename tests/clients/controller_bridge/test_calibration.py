"""Operator-side calibration: what it does to poses, the forward alignment, its JSON form."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clients.controller_bridge.calibration import PoseCalibration, forward_alignment
from clients.controller_bridge.errors import CalibrationError
from protocol.rotations import axis_angle_to_matrix as rotation_about
from protocol.rotations import matrix_to_quaternion, quaternion_to_matrix


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    axis = rng.normal(size=3)
    return rotation_about(axis, float(rng.uniform(-math.pi, math.pi)))


def test_identity_leaves_poses_alone() -> None:
    calibration = PoseCalibration()
    p, q = calibration.apply([0.1, 0.2, 0.3], [1, 0, 0, 0])
    assert p == pytest.approx([0.1, 0.2, 0.3]) and q == pytest.approx([1, 0, 0, 0])
    assert calibration.is_identity


def test_motion_deltas_are_rotated_and_scaled_and_orientation_is_rotated() -> None:
    rng = np.random.default_rng(1)
    rotation = _random_rotation(rng)
    calibration = PoseCalibration(rotation=rotation, scale=2.0)
    a, b = rng.normal(size=3), rng.normal(size=3)
    device_q = matrix_to_quaternion(_random_rotation(rng))
    pa, qa = calibration.apply(a, device_q)
    pb, _ = calibration.apply(b, device_q)
    # The server's clutch only sees deltas: they come out scaled and re-aimed.
    np.testing.assert_allclose(np.subtract(pb, pa), 2.0 * rotation @ (b - a), atol=1e-12)
    np.testing.assert_allclose(quaternion_to_matrix(np.asarray(qa)),
                               rotation @ quaternion_to_matrix(device_q), atol=1e-9)


def test_pose_offset_is_applied_in_the_device_frame() -> None:
    quarter_turn = matrix_to_quaternion(rotation_about([0, 0, 1], math.pi / 2))
    calibration = PoseCalibration(offsets={"pose_offset": {"p": [0.1, 0, 0]}})
    p, _ = calibration.apply([0, 0, 0], quarter_turn)
    assert p == pytest.approx([0.0, 0.1, 0.0], abs=1e-12)  # device x axis points along world y


@pytest.mark.parametrize("frame", ["y_up", "z_up"])
def test_forward_alignment_turns_the_operators_forward_into_the_frames(frame: str) -> None:
    forward = {"y_up": np.array([0, 0, -1.0]), "z_up": np.array([1.0, 0, 0])}[frame]
    up = {"y_up": np.array([0, 1.0, 0]), "z_up": np.array([0, 0, 1.0])}[frame]
    for angle in (0.0, 0.7, -2.0, math.pi):
        operator_forward = rotation_about(up, angle) @ forward
        start = np.array([0.3, 1.2, -0.4])
        end = start + 0.2 * operator_forward + 0.05 * up  # a little lift is ignored
        rotation = forward_alignment(start, end, frame)  # type: ignore[arg-type]
        np.testing.assert_allclose(rotation @ operator_forward, forward, atol=1e-9)
        np.testing.assert_allclose(rotation @ up, up, atol=1e-12)


def test_forward_alignment_needs_a_real_stroke() -> None:
    with pytest.raises(CalibrationError, match="at least"):
        forward_alignment([0, 0, 0], [0, 0.3, -0.01])  # mostly vertical


def test_json_round_trip_and_validation() -> None:
    calibration = PoseCalibration(rotation=rotation_about([0, 1, 0], 0.5), scale=1.5,
                                  offsets={"dead_zone": 0.2})
    again = PoseCalibration.from_json(calibration.to_json())
    np.testing.assert_allclose(again.rotation, calibration.rotation)
    assert (again.scale, again.offsets) == (1.5, {"dead_zone": 0.2})
    with pytest.raises(CalibrationError):
        PoseCalibration(rotation=np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(CalibrationError):
        PoseCalibration(scale=0.0)
    with pytest.raises(CalibrationError, match="unreadable"):
        PoseCalibration.from_json({"scale": 1.0})
