"""`operator_pregrasp`'s "over" operator: the sessions' press, the open hand over the object."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from policies.grasp.hand_geometry import HAND_KEYPOINTS
from policies.grasp.operator_pregrasp import OperatorPregraspModel, operator_pregrasp

# The xArm7's rest wrist: fingers down, the palm facing back toward the robot.
REST_WRIST = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
OVER = OperatorPregraspModel(style="over")


def test_the_over_operator_keeps_the_wrist_and_holds_the_open_hand_clear_over_the_object() -> None:
    points = np.random.default_rng(6).normal([0.45, -0.05, 0.03], 0.01, (128, 3))
    centre, top = points.mean(axis=0), points[:, 2].max()
    for seed in range(20):
        pose = operator_pregrasp(points, np.random.default_rng(seed), OVER, wrist=REST_WRIST)
        rotation = pose[:3, :3]
        turned = np.degrees(Rotation.from_matrix(rotation @ REST_WRIST.T).magnitude())
        assert turned < 30  # sloppy (8 deg rms), but the wrist was left as it was
        grasp_point = pose[:3, :3] @ np.asarray(OVER.grasp_point) + pose[:3, 3]
        assert np.linalg.norm(grasp_point[:2] - centre[:2]) < 0.05  # over the object
        lowest = (pose[:3, 3] + HAND_KEYPOINTS @ rotation.T)[:, 2].min()
        assert 0.04 - 1e-9 <= lowest - top <= 0.06 + 1e-9  # clear of its top


def test_the_over_operator_needs_the_wrist_it_keeps() -> None:
    points = np.zeros((8, 3))
    with pytest.raises(ValueError, match="wrist"):
        operator_pregrasp(points, np.random.default_rng(0), OVER)
    with pytest.raises(ValueError, match="over"):
        operator_pregrasp(points, np.random.default_rng(0), OperatorPregraspModel(style="beside"))
