import numpy as np
import pytest

from policies.errors import PolicyInputError
from policies.geometry import transform_points
from policies.switcher.features import (
    DEFAULT_CAMERA_POSE,
    VARIANTS,
    build_features,
    camera_pose_of,
    vector_dim,
)


def _frame(t: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    points = rng.normal([0.45, 0.0, 0.05], 0.02, (t, 32, 3))
    q = rng.normal(0, 0.3, (t, 13))
    pose = np.tile([0.3, 0.0, 0.3, 1.0, 0.0, 0.0, 0.0], (t, 1))
    return points, q, pose


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_variant_has_the_documented_shapes(variant: str) -> None:
    points, q, pose = _frame()
    features = build_features(variant, points, q, pose)
    assert features.vector.shape == (5, vector_dim(variant, 13))
    assert (features.points is None) == (variant == "mean_point")


def test_ablations_carry_what_they_say() -> None:
    points, q, pose = _frame()
    camera = build_features("camera_frame", points, q, pose)
    # Back in the base frame, the camera-frame cloud is the original cloud.
    assert np.allclose(transform_points(DEFAULT_CAMERA_POSE, camera.points), points, atol=1e-5)
    mean = build_features("mean_point", points, q, pose)
    assert np.allclose(mean.vector[:, :3], points.mean(axis=1), atol=1e-6)
    ee = build_features("ee_pose", points, q, pose)
    assert np.allclose(ee.vector[0], [0.3, 0.0, 0.3, 1, 0, 0, 0, 1, 0], atol=1e-6)  # xyz + 6D of I


def test_bad_input_is_refused() -> None:
    points, q, pose = _frame()
    with pytest.raises(PolicyInputError, match="unknown switcher variant"):
        build_features("rgb", points, q, pose)
    points[0, 0, 0] = np.nan
    with pytest.raises(PolicyInputError, match="non-finite"):
        build_features("default", points, q, pose)


def test_a_recorded_camera_gives_the_pose_the_camera_frame_cloud_is_seen_from() -> None:
    # Recordings from before the camera was recorded: it was on its mount.
    assert np.allclose(camera_pose_of(None), DEFAULT_CAMERA_POSE)
    assert np.allclose(camera_pose_of({"eye": [0.965, 0.0, 0.55], "target": [0.465, 0.0, 0.05]}),
                       DEFAULT_CAMERA_POSE)
    moved = camera_pose_of({"eye": [1.0, 0.2, 0.6], "target": [0.4, -0.05, 0.0]})
    points, q, pose = _frame()
    seen = build_features("camera_frame", points, q, pose, moved).points
    assert np.allclose(transform_points(moved, seen), points, atol=1e-5)
    assert not np.allclose(seen, build_features("camera_frame", points, q, pose).points, atol=1e-2)
    # Only the camera-frame cloud depends on the camera.
    for variant in ("default", "mean_point", "ee_pose"):
        a = build_features(variant, points, q, pose, moved)
        b = build_features(variant, points, q, pose)
        assert np.array_equal(a.vector, b.vector)
    for bad in ({"eye": [1.0, 0.0]}, {"eye": [1, 0, 0], "target": [1, 0, 0]}, {"target": [0, 0, 0]},
                {"eye": [np.nan, 0, 0], "target": [0, 0, 0]}):
        with pytest.raises(PolicyInputError, match="camera"):
            camera_pose_of(bad)
