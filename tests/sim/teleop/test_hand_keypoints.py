"""Keypoint order, device joint-set mappings, and the hand frame."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from protocol.hand import HAND_KEYPOINT_NAMES
from sim.teleop.errors import InvalidKeypointsError
from sim.teleop.hand_keypoints import (
    ARKIT_JOINT_NAMES,
    KEYPOINT_NAMES,
    OPENXR_JOINT_NAMES,
    VISIONOS_JOINT_NAMES,
    WEBXR_JOINT_NAMES,
    from_mediapipe,
    from_openxr,
    from_visionos,
    from_webxr,
    hand_frame,
    keypoints_from,
    to_hand_frame,
)
from sim.teleop.synthetic_hand import synthetic_hand

# Written out by hand from the specs (not derived from the module's tables).
EXPECTED_OPENXR = [1, 2, 3, 4, 5, 7, 8, 9, 10, 12, 13, 14, 15, 17, 18, 19, 20, 22, 23, 24, 25]
EXPECTED_VISIONOS = [0, 1, 2, 3, 4, 6, 7, 8, 9, 11, 12, 13, 14, 16, 17, 18, 19, 21, 22, 23, 24]


def _indexed_joints(n: int) -> np.ndarray:
    """Joint i sits at (i, 0, 0): the output then says which joint each keypoint came from."""
    joints = np.zeros((n, 3))
    joints[:, 0] = np.arange(n)
    return joints


def test_keypoint_order_is_mediapipes_and_the_protocols() -> None:
    assert KEYPOINT_NAMES == HAND_KEYPOINT_NAMES
    assert KEYPOINT_NAMES[4] == "thumb_tip" and KEYPOINT_NAMES[17] == "pinky_mcp"


def test_device_joint_tables_match_their_specs() -> None:
    assert len(OPENXR_JOINT_NAMES) == 26 and len(WEBXR_JOINT_NAMES) == 25
    assert OPENXR_JOINT_NAMES[0] == "PALM" and OPENXR_JOINT_NAMES[7] == "INDEX_PROXIMAL"
    assert OPENXR_JOINT_NAMES[25] == "LITTLE_TIP" and WEBXR_JOINT_NAMES[0] == "WRIST"
    assert len(VISIONOS_JOINT_NAMES) == 25 and len(ARKIT_JOINT_NAMES) == 27
    assert VISIONOS_JOINT_NAMES[5] == "indexFingerMetacarpal"
    assert VISIONOS_JOINT_NAMES[24] == "littleFingerTip"


def test_openxr_webxr_visionos_map_to_the_right_joints() -> None:
    assert from_openxr(_indexed_joints(26))[:, 0].tolist() == EXPECTED_OPENXR
    assert from_webxr(_indexed_joints(25))[:, 0].tolist() == [i - 1 for i in EXPECTED_OPENXR]
    assert from_visionos(_indexed_joints(25))[:, 0].tolist() == EXPECTED_VISIONOS
    assert keypoints_from(_indexed_joints(27), "arkit")[:, 0].tolist() == EXPECTED_VISIONOS
    assert from_mediapipe(_indexed_joints(21))[:, 0].tolist() == list(range(21))


def test_poses_and_batches_are_accepted() -> None:
    poses = np.tile(np.eye(4), (2, 26, 1, 1))
    poses[..., :3, 3] = _indexed_joints(26)
    keypoints = from_openxr(poses)
    assert keypoints.shape == (2, 21, 3)
    assert keypoints[1, :, 0].tolist() == EXPECTED_OPENXR


def test_wrong_shapes_and_values_raise() -> None:
    with pytest.raises(InvalidKeypointsError, match="26 joints"):
        from_openxr(np.zeros((25, 3)))
    with pytest.raises(InvalidKeypointsError, match="non-finite"):
        from_webxr(np.full((25, 3), np.nan))
    with pytest.raises(InvalidKeypointsError, match="unknown hand layout"):
        keypoints_from(np.zeros((21, 3)), "leap")
    with pytest.raises(InvalidKeypointsError):
        to_hand_frame(np.zeros((2, 21, 3)))
    with pytest.raises(InvalidKeypointsError, match="handedness"):
        hand_frame(synthetic_hand(0.0), "both")  # type: ignore[arg-type]


@pytest.mark.parametrize("handedness", ["right", "left"])
def test_hand_frame_axes(handedness: str) -> None:
    points = synthetic_hand(0.0, handedness)  # type: ignore[arg-type]
    # Built in the hand frame already, so the estimated frame is (close to) the identity.
    frame = hand_frame(points, handedness)  # type: ignore[arg-type]
    np.testing.assert_allclose(frame, np.eye(4), atol=0.05)
    closed = to_hand_frame(synthetic_hand(1.0, handedness), handedness)  # type: ignore[arg-type]
    assert np.all(closed[[8, 12, 16, 20], 0] > 0.01)  # fingertips close towards +x, the palm side
    thumb_side = 1.0 if handedness == "right" else -1.0
    assert thumb_side * to_hand_frame(points, handedness)[4, 1] > 0.05  # type: ignore[arg-type]


def test_hand_frame_follows_a_rigid_motion() -> None:
    rng = np.random.default_rng(7)
    pose = np.eye(4)
    pose[:3, :3] = pin.exp3(rng.normal(size=3))
    pose[:3, 3] = rng.normal(size=3)
    points = synthetic_hand(0.6)
    moved = points @ pose[:3, :3].T + pose[:3, 3]
    np.testing.assert_allclose(hand_frame(moved), pose @ hand_frame(points), atol=1e-9)
    np.testing.assert_allclose(to_hand_frame(moved), to_hand_frame(points), atol=1e-9)
