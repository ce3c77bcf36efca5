"""Alignment inversion: the device pose it proposes makes the server's clutch land on target.

The server's mapping is re-implemented here from its documented formula (docs/protocol.md,
``sim.teleop.clutch``) as the oracle, so the inversion is checked against the forward map.
"""

import numpy as np
import pytest

from clients.sim_operator.alignment import TrackingAlignment
from clients.sim_operator.errors import SimOperatorError
from protocol import Alignment
from protocol.rotations import angle_between, axis_angle_to_matrix

OPENXR_TO_ROBOT = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _random_rotation(rng: np.random.Generator) -> np.ndarray:
    return axis_angle_to_matrix(rng.normal(size=3), rng.uniform(0, np.pi))


def _server_target(rotation: np.ndarray, scale: float, device0, ee0, device):
    """T_e = clutch(T_c) as the server computes it, world-frame convention."""
    (pc0, rc0), (pe0, re0), (pc, rc) = device0, ee0, device
    position = pe0 + scale * rotation @ (pc - pc0)
    orientation = (rotation @ rc) @ (rotation @ rc0).T @ re0
    return position, orientation


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("scale", [1.0, 0.5, 2.0])
def test_inverse_lands_the_server_target_on_the_goal(seed: int, scale: float) -> None:
    rng = np.random.default_rng(seed)
    alignment = TrackingAlignment(OPENXR_TO_ROBOT if seed == 0 else _random_rotation(rng), scale)
    device0 = (rng.normal(size=3), _random_rotation(rng))
    ee0 = (rng.normal(size=3) * 0.3, _random_rotation(rng))
    goal_p, goal_r = rng.normal(size=3) * 0.3, _random_rotation(rng)
    device_p, device_r = alignment.device_pose_for(
        goal_p, goal_r, ee_engage_position=ee0[0], ee_engage_rotation=ee0[1],
        device_engage_position=device0[0], device_engage_rotation=device0[1])
    position, orientation = _server_target(alignment.rotation, scale, device0, ee0,
                                           (device_p, device_r))
    assert np.allclose(position, goal_p, atol=1e-9)
    assert angle_between(orientation, goal_r) < 1e-9


def test_openxr_directions_are_what_an_operator_expects() -> None:
    alignment = TrackingAlignment(OPENXR_TO_ROBOT, 1.0)
    # To move the robot forward (+x base) the hand moves forward in OpenXR (-z).
    assert np.allclose(alignment.tracking_translation([0.1, 0, 0]), [0, 0, -0.1])
    # Up is up.
    assert np.allclose(alignment.tracking_translation([0, 0, 0.1]), [0, 0.1, 0])
    # Round trips.
    delta = np.array([0.03, -0.02, 0.05])
    assert np.allclose(alignment.base_translation(alignment.tracking_translation(delta)), delta)
    turn = axis_angle_to_matrix([0, 0, 1], 0.4)
    assert np.allclose(alignment.base_rotation(alignment.tracking_rotation(turn)), turn)


def test_from_welcome_and_bad_alignments() -> None:
    wire = Alignment(rotation=list(OPENXR_TO_ROBOT.reshape(-1)), scale=0.8)
    alignment = TrackingAlignment.from_welcome(wire)
    assert np.allclose(alignment.rotation, OPENXR_TO_ROBOT) and alignment.scale == 0.8
    with pytest.raises(SimOperatorError):
        TrackingAlignment(np.diag([1.0, 1.0, -1.0]), 1.0)  # a reflection
    with pytest.raises(SimOperatorError):
        TrackingAlignment(np.eye(3), 0.0)
