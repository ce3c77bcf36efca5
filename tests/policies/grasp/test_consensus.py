import numpy as np

from policies.grasp.consensus import neighbour_counts
from protocol.rotations import axis_angle_to_matrix


def _pose(position: list[float], angle: float = 0.0) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = axis_angle_to_matrix([0.0, 0.0, 1.0], angle)
    pose[:3, 3] = position
    return pose


def test_neighbours_need_both_a_near_position_and_a_near_orientation() -> None:
    wrists = np.stack([
        _pose([0.0, 0.0, 0.0]), _pose([0.01, 0.0, 0.0]), _pose([0.0, 0.012, 0.0], 0.3),
        _pose([0.05, 0.0, 0.0]),  # too far away
        _pose([0.0, 0.0, 0.005], np.pi / 2),  # in place, but turned 90 degrees
    ])
    counts = neighbour_counts(wrists, radius_m=0.02, max_angle_rad=np.radians(30))
    assert counts.tolist() == [2, 2, 2, 0, 0]
    # A wider angle takes the turned one in; at 1.1 cm only the first two stay neighbours.
    assert neighbour_counts(wrists, 0.02, np.radians(100)).tolist() == [3, 3, 3, 0, 3]
    assert neighbour_counts(wrists, 0.011, np.radians(30)).tolist() == [1, 1, 0, 0, 0]
