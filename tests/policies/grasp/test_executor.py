"""End to end in the real simulator: approach, close and lift a can."""

import numpy as np
import pytest

from policies.geometry import pose7_to_matrix
from policies.grasp.executor import GraspExecutor
from policies.grasp.hand_pose import HandPose

PALM_DOWN = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@pytest.fixture(scope="module")
def workcell():
    from sim.workcell import Workcell

    with Workcell("pick_place") as cell:
        yield cell


def _grasp_over(centre: np.ndarray, height_above_centre: float) -> HandPose:
    wrist = np.eye(4)
    wrist[:3, :3] = PALM_DOWN
    # Object centre 8 cm along the fingers, 1 cm to the little-finger side, palm at the top.
    wrist[:3, 3] = centre - PALM_DOWN @ np.array([0.01, height_above_centre, 0.08])
    return HandPose(wrist, np.array([-1.8, 1.6, 1.6, 1.6, 1.6, 0.8]))


@pytest.mark.slow
def test_a_top_down_grasp_lifts_a_can_from_the_rest_pose(workcell) -> None:
    obs = workcell.reset(seed=0, options={"object_id": "cylinder_00"})
    can = pose7_to_matrix(obs.objects["cylinder_00"])
    outcome = GraspExecutor(workcell).execute(_grasp_over(can[:3, 3], 0.048))
    assert outcome.success, outcome
    assert outcome.object_rise > 0.05 and outcome.phase_steps["transit"] > 0


@pytest.mark.slow
def test_a_grasp_beside_the_object_lifts_nothing(workcell) -> None:
    obs = workcell.reset(seed=0, options={"object_id": "cylinder_00"})
    centre = pose7_to_matrix(obs.objects["cylinder_00"])[:3, 3] + np.array([0.0, 0.15, 0.0])
    outcome = GraspExecutor(workcell).execute(_grasp_over(centre, 0.048))
    assert not outcome.success and outcome.reason == "not_lifted"
