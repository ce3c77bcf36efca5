"""Device layouts -> 21 keypoints in the wrist frame (the tables themselves are checked against
their specs in tests/sim/teleop/test_hand_keypoints.py, through the re-export)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from protocol.hand_layouts import (
    LAYOUTS,
    WEBXR_JOINT_IDS,
    InvalidHandJoints,
    layouts_as_json,
    wrist_frame_hand,
)

# The 25 joint strings of the WebXR Hand Input spec, written out by hand in XRHand order.
WEBXR_SPEC_IDS = [
    "wrist",
    "thumb-metacarpal", "thumb-phalanx-proximal", "thumb-phalanx-distal", "thumb-tip",
    *(f"{finger}-{bone}" for finger in ("index-finger", "middle-finger", "ring-finger",
                                        "pinky-finger")
      for bone in ("metacarpal", "phalanx-proximal", "phalanx-intermediate", "phalanx-distal",
                   "tip")),
]


def test_webxr_joint_ids_are_the_specs() -> None:
    assert list(WEBXR_JOINT_IDS) == WEBXR_SPEC_IDS


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    pose[:3, 3] = rng.normal(size=3)
    return pose


@pytest.mark.parametrize("layout", ["webxr", "openxr", "visionos", "arkit"])
def test_wrist_frame_keypoints_do_not_depend_on_where_the_hand_is(layout: str) -> None:
    rng = np.random.default_rng(3)
    n = LAYOUTS[layout].num_joints
    local = np.tile(np.eye(4), (n, 1, 1))
    local[:, :3, 3] = rng.uniform(-0.1, 0.1, size=(n, 3))
    wrist_index = LAYOUTS[layout].indices[0]
    local[wrist_index] = np.eye(4)  # joints given in the wrist's own frame
    world = _random_pose(rng)
    wrist, keypoints = wrist_frame_hand(world @ local, layout)
    np.testing.assert_allclose(wrist, world, atol=1e-12)
    np.testing.assert_allclose(keypoints, local[LAYOUTS[layout].indices, :3, 3], atol=1e-12)
    assert np.allclose(keypoints[0], 0.0)


def test_bad_joint_poses_are_refused() -> None:
    with pytest.raises(InvalidHandJoints, match="25 joints"):
        wrist_frame_hand(np.tile(np.eye(4), (26, 1, 1)), "webxr")
    poses = np.tile(np.eye(4), (25, 1, 1))
    poses[0, 0, 0] = 2.0
    with pytest.raises(InvalidHandJoints, match="rigid"):
        wrist_frame_hand(poses, "webxr")
    poses[0, 0, 0] = np.nan
    with pytest.raises(InvalidHandJoints, match="non-finite"):
        wrist_frame_hand(poses, "webxr")
    with pytest.raises(InvalidHandJoints, match="unknown hand layout"):
        wrist_frame_hand(poses, "leap")


def test_layouts_as_json_carries_the_same_indices() -> None:
    tables = layouts_as_json()
    assert len(tables["keypoints"]) == 21
    webxr = tables["layouts"]["webxr"]
    assert webxr["keypoint_indices"] == LAYOUTS["webxr"].indices.tolist()
    assert webxr["joint_ids"][webxr["keypoint_indices"][8]] == "index-finger-tip"
