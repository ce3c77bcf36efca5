"""Geometric point clouds: visibility (back faces, self-occlusion), depth noise, base frame."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from sim.errors import SimError
from sim.pointcloud import (
    NO_NOISE,
    CameraSpec,
    DepthNoise,
    PointCloudError,
    add_depth_noise,
    geometric_point_cloud,
    rendered_point_cloud,
    resample,
    sample_surface,
    visible_mask,
)

CAMERA_ON_X = CameraSpec(eye=(1.0, 0.0, 0.0), target=(0.0, 0.0, 0.0))


def test_camera_rotation_is_orthonormal_and_looks_at_the_target() -> None:
    cam = CameraSpec(eye=(0.4, -0.2, 0.6), target=(-0.1, 0.1, 0.0))
    rot = cam.rotation()
    assert np.allclose(rot.T @ rot, np.eye(3)) and np.linalg.det(rot) == pytest.approx(1.0)
    forward = np.subtract(cam.target, cam.eye)
    assert np.allclose(rot[:, 0], forward / np.linalg.norm(forward))
    assert rot[2, 2] > 0  # camera up has a positive world z component
    with pytest.raises(SimError):
        CameraSpec(eye=(0, 0, 0), target=(0, 0, 0)).rotation()


def test_surface_samples_lie_on_the_mesh_with_outward_normals() -> None:
    box = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    points, normals = sample_surface(box, 2000, np.random.default_rng(0))
    assert np.allclose(np.abs(points).max(axis=0), [0.05, 0.1, 0.15], atol=1e-9)
    on_face = np.isclose(np.abs(points), [0.05, 0.1, 0.15]).any(axis=1)
    assert on_face.all()
    assert (np.einsum("ij,ij->i", points, normals) > 0).all()


def test_back_faces_are_culled() -> None:
    box = trimesh.creation.box(extents=[0.1, 0.1, 0.1])
    points, normals = sample_surface(box, 4000, np.random.default_rng(1))
    visible = visible_mask(points, normals, CAMERA_ON_X)
    # Seen from +x only the +x face (and nothing facing away) can be visible.
    assert np.allclose(points[visible, 0], 0.05)
    assert visible.sum() > 0.9 * np.isclose(points[:, 0], 0.05).sum()


def test_front_surface_occludes_the_one_behind_it() -> None:
    # Two parallel squares facing the camera; the near one hides the centre of the far one.
    rng = np.random.default_rng(2)
    near = np.c_[np.full(2000, 0.2), rng.uniform(-0.05, 0.05, (2000, 2))]
    far = np.c_[np.full(2000, 0.0), rng.uniform(-0.1, 0.1, (2000, 2))]
    points = np.vstack([near, far])
    normals = np.tile([1.0, 0.0, 0.0], (len(points), 1))
    visible = visible_mask(points, normals, CAMERA_ON_X)
    assert visible[:2000].all()
    far_visible = visible[2000:]
    # Far points well inside the near square's shadow are hidden, far points outside it are not.
    # The near square (half width 0.05 at 0.8 m) shadows |y|, |z| < 0.0625 on the far one.
    shadow = np.abs(far[:, 1:]).max(axis=1) < 0.055
    outside = np.abs(far[:, 1:]).max(axis=1) > 0.07
    assert not far_visible[shadow].any()
    assert far_visible[outside].mean() > 0.95


def test_depth_noise_moves_points_along_the_camera_ray_with_the_configured_spread() -> None:
    rng = np.random.default_rng(3)
    points = np.c_[np.zeros(20000), rng.uniform(-0.05, 0.05, (20000, 2))]
    noise = DepthNoise(base=0.002, quadratic=0.0)
    noisy = add_depth_noise(points, CAMERA_ON_X, noise, rng)
    eye = np.asarray(CAMERA_ON_X.eye)
    before, after = points - eye, noisy - eye
    # Same ray: the displacement is parallel to the ray.
    cross = np.linalg.norm(np.cross(before, after), axis=1) / np.linalg.norm(before, axis=1) ** 2
    assert cross.max() < 1e-9
    depth_change = after[:, 0] - before[:, 0]  # camera looks along -x, depth along x
    assert np.std(depth_change) == pytest.approx(0.002, rel=0.05)
    assert abs(np.mean(depth_change)) < 1e-4
    assert np.array_equal(add_depth_noise(points, CAMERA_ON_X, NO_NOISE, rng), points)


def test_resample_returns_exactly_n_and_keeps_every_point_when_upsampling() -> None:
    rng = np.random.default_rng(4)
    points = rng.normal(size=(10, 3))
    up = resample(points, 64, rng)
    assert up.shape == (64, 3)
    assert {tuple(p) for p in points} == {tuple(p) for p in up}
    down = resample(rng.normal(size=(1000, 3)), 64, rng)
    assert down.shape == (64, 3) and len({tuple(p) for p in down}) == 64
    with pytest.raises(PointCloudError):
        resample(np.zeros((0, 3)), 8, rng)


def test_geometric_cloud_is_in_the_base_frame_and_only_shows_the_camera_side() -> None:
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.1, sections=32)
    T_world_obj = np.eye(4)
    T_world_obj[:3, 3] = [-0.1, 0.05, 0.05]
    T_world_base = np.eye(4)
    T_world_base[:3, 3] = [-0.6, 0.0, 0.0]
    camera = CameraSpec(eye=(0.4, 0.05, 0.05), target=(-0.1, 0.05, 0.05))
    cloud = geometric_point_cloud(
        mesh, T_world_obj, np.linalg.inv(T_world_base), 512, np.random.default_rng(5),
        camera=camera, noise=NO_NOISE,
    )
    assert cloud.shape == (512, 3) and cloud.dtype == np.float32
    centre_in_base = T_world_obj[:3, 3] - T_world_base[:3, 3]
    local = cloud - centre_in_base
    radial = np.linalg.norm(local[:, :2], axis=1)
    assert np.allclose(radial, 0.03, atol=1e-3) and np.all(np.abs(local[:, 2]) <= 0.05 + 1e-6)
    assert np.all(local[:, 0] > -1e-6)  # only the half facing the camera (+x)


def test_geometric_cloud_noise_is_visible_and_bounded() -> None:
    mesh = trimesh.creation.box(extents=[0.05, 0.05, 0.05])
    args = (mesh, np.eye(4), np.eye(4), 256)
    clean = geometric_point_cloud(*args, np.random.default_rng(6), camera=CAMERA_ON_X,
                                  noise=NO_NOISE)
    noisy = geometric_point_cloud(*args, np.random.default_rng(6), camera=CAMERA_ON_X,
                                  noise=DepthNoise(0.003, 0.0))
    assert np.allclose(clean[:, 0], 0.025, atol=1e-6)
    spread = noisy[:, 0] - 0.025
    assert 0.002 < np.std(spread) < 0.004 and np.abs(spread).max() < 0.02


def test_rendered_cloud_masks_by_segment_and_depth() -> None:
    position = np.zeros((4, 4, 4), dtype=np.float32)
    position[..., 2] = -1.0  # everything 1 m in front of a GL camera (looks along -z)
    position[0, 0, 2] = 0.0  # a pixel without geometry
    segmentation = np.zeros((4, 4), dtype=np.int64)
    segmentation[:2, :2] = 7
    cloud = rendered_point_cloud(
        position, segmentation, 7, np.eye(4), np.eye(4), 10, np.random.default_rng(0)
    )
    assert cloud.shape == (10, 3) and np.allclose(cloud[:, 2], -1.0)
    with pytest.raises(PointCloudError):
        rendered_point_cloud(position, segmentation, 3, np.eye(4), np.eye(4), 10,
                             np.random.default_rng(0))
    with pytest.raises(PointCloudError):
        rendered_point_cloud(position[..., :2], segmentation, 7, np.eye(4), np.eye(4), 10,
                             np.random.default_rng(0))


def test_jittered_camera_stays_within_its_bounds() -> None:
    from sim.pointcloud import DEFAULT_CAMERA, MAX_CAMERA_JITTER, jittered_camera

    rng = np.random.default_rng(0)
    assert jittered_camera(DEFAULT_CAMERA, 0.0, rng) is DEFAULT_CAMERA
    mounts = [jittered_camera(DEFAULT_CAMERA, 0.1, rng) for _ in range(200)]
    eyes = np.array([m.eye for m in mounts]) - np.asarray(DEFAULT_CAMERA.eye)
    targets = np.array([m.target for m in mounts]) - np.asarray(DEFAULT_CAMERA.target)
    assert np.abs(eyes).max() <= 0.1 and np.abs(eyes).max() > 0.09  # the whole range is used
    assert np.abs(targets).max() <= 0.05
    assert all(m.width == DEFAULT_CAMERA.width and m.fov_y == DEFAULT_CAMERA.fov_y for m in mounts)
    for bad in (-0.01, MAX_CAMERA_JITTER + 0.01):
        with pytest.raises(SimError, match="camera_jitter"):
            jittered_camera(DEFAULT_CAMERA, bad, rng)
