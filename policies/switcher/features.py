"""What the switcher sees, for the default model and for the three ablations of Table III.

- ``default``: the object point cloud in the robot base frame, and the joint positions (arm and
  hand), as in Neural Teleop eq. (4)-(5).
- ``camera_frame``: the same cloud expressed in the camera frame ("Cam Coord PC"), joints kept.
- ``mean_point``: the cloud replaced by its centroid, joints kept ("Mean Point").
- ``ee_pose``: base-frame cloud, but the end-effector pose replaces the joint positions, so the
  network no longer knows how the fingers are shaped ("EE Pose").

Every variant maps a frame (or a batch of frames) to a `SwitcherFeatures`: an optional (…, N, 3)
cloud for the PointNet and a flat vector for the MLP head.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np

from policies.errors import PolicyInputError
from policies.geometry import look_at, pose7_to_matrix, rotation_to_6d, transform_points
from sim.layout import camera_in_base

SwitcherVariant = Literal["default", "camera_frame", "mean_point", "ee_pose"]
VARIANTS: tuple[SwitcherVariant, ...] = ("default", "camera_frame", "mean_point", "ee_pose")

def camera_pose_of(camera: Mapping[str, Sequence[float]] | None) -> np.ndarray:
    """4x4 camera pose in the robot base frame from a recording's ``camera`` entry (``eye`` and
    the ``target`` it looks at, base frame; `sim.workcell.Workcell.camera_in_base`). None, for
    recordings from before the camera was recorded: the camera was then always at its mount."""
    if camera is None:
        return DEFAULT_CAMERA_POSE.copy()
    try:
        eye, target = (np.asarray(camera[k], dtype=np.float64) for k in ("eye", "target"))
    except (KeyError, TypeError, ValueError) as exc:
        raise PolicyInputError(f"camera entry needs 'eye' and 'target' points: {exc}") from exc
    if eye.shape != (3,) or target.shape != (3,) or not np.all(np.isfinite([eye, target])):
        raise PolicyInputError(f"camera eye and target must be finite 3-vectors: {camera!r}")
    if np.linalg.norm(target - eye) < 1e-9:
        raise PolicyInputError("camera eye and target coincide")
    return look_at(eye, target)


# The workcell's mounted depth camera (`sim.pointcloud.DEFAULT_CAMERA`) in the robot base frame:
# in front of the robot looking back at the table, like the seed's RealSense L515. The ablation
# only needs the cloud in *a* fixed camera frame; this is the one the points come from.
DEFAULT_CAMERA_POSE: np.ndarray = camera_pose_of(camera_in_base())


@dataclass(frozen=True)
class SwitcherFeatures:
    """Network inputs: `points` (…, N, 3) or None, and `vector` (…, D), both float32."""

    points: np.ndarray | None
    vector: np.ndarray


def uses_points(variant: SwitcherVariant) -> bool:
    """Whether the variant runs a PointNet over a cloud (all but ``mean_point``)."""
    return variant != "mean_point"


def vector_dim(variant: SwitcherVariant, n_joints: int) -> int:
    """Length of the MLP-head vector for `variant` with `n_joints` joint positions."""
    if variant == "ee_pose":
        return 9  # position + 6D rotation
    if variant == "mean_point":
        return 3 + n_joints
    return n_joints


def _check_variant(variant: str) -> SwitcherVariant:
    if variant not in VARIANTS:
        raise PolicyInputError(
            f"unknown switcher variant {variant!r}; known: {', '.join(VARIANTS)}")
    return variant


def ee_pose_vector(ee_pose: np.ndarray) -> np.ndarray:
    """(…, 7) [xyz, wxyz] -> (…, 9) [xyz, 6D rotation]."""
    m = pose7_to_matrix(ee_pose)
    return np.concatenate([m[..., :3, 3], rotation_to_6d(m[..., :3, :3])], axis=-1)


def build_features(
    variant: str,
    points_base: np.ndarray,
    joint_q: np.ndarray,
    ee_pose: np.ndarray,
    camera_pose: np.ndarray = DEFAULT_CAMERA_POSE,
) -> SwitcherFeatures:
    """Features of frames with clouds `points_base` (…, N, 3) in the robot base frame, joint
    positions `joint_q` (…, J) and end-effector poses `ee_pose` (…, 7)."""
    variant = _check_variant(variant)
    points_base = np.asarray(points_base, dtype=np.float64)
    joint_q = np.asarray(joint_q, dtype=np.float64)
    ee_pose = np.asarray(ee_pose, dtype=np.float64)
    if points_base.ndim < 2 or points_base.shape[-1] != 3 or points_base.shape[-2] == 0:
        raise PolicyInputError(f"points must be (…, N>0, 3), got {points_base.shape}")
    for name, value in (("points", points_base), ("joint_q", joint_q), ("ee_pose", ee_pose)):
        if not np.all(np.isfinite(value)):
            raise PolicyInputError(f"{name} has non-finite entries")
    if variant == "default":
        return SwitcherFeatures(points_base.astype(np.float32), joint_q.astype(np.float32))
    if variant == "camera_frame":
        base_to_camera = np.linalg.inv(camera_pose)
        points_cam = transform_points(base_to_camera, points_base)
        return SwitcherFeatures(points_cam.astype(np.float32), joint_q.astype(np.float32))
    if variant == "mean_point":
        centroid = points_base.mean(axis=-2)
        vector = np.concatenate([centroid, joint_q], axis=-1)
        return SwitcherFeatures(None, vector.astype(np.float32))
    return SwitcherFeatures(points_base.astype(np.float32),
                            ee_pose_vector(ee_pose).astype(np.float32))
