"""Point clouds from the rendered, segmented depth camera (software Vulkan here)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree


@pytest.mark.slow
def test_camera_cloud_matches_the_geometric_cloud_of_the_same_view() -> None:
    from sim.workcell import Workcell

    cell = Workcell("pick_place", camera=True)
    try:
        obs = cell.reset(3)
        camera = cell.object_points(512, source="camera", rng=np.random.default_rng(0))
        geometry = cell.object_points(512, rng=np.random.default_rng(0))
        assert camera.shape == (512, 3) and camera.dtype == np.float32
        # Both see the same side of the same object: they overlap to a few millimetres
        # (1 mm depth quantisation of the renderer, ~2 mm simulated noise, 128 px).
        to_geometry = cKDTree(geometry).query(camera)[0]
        to_camera = cKDTree(camera).query(geometry)[0]
        assert to_geometry.mean() < 0.006 and to_camera.mean() < 0.006
        # And they are where the object is, in the base frame.
        centre = obs.objects[obs.target_object][:3]
        assert np.linalg.norm(camera.mean(axis=0)[:2] - centre[:2]) < 0.03
        # Moving the object moves the camera's cloud with it (the view is re-rendered).
        import sapien

        env = cell.env
        moved = env.actor_pose_world(env.target)
        env.target.set_pose(sapien.Pose(p=list(moved.p + [0.0, 0.05, 0.0]), q=list(moved.q)))
        shifted = cell.object_points(512, source="camera", rng=np.random.default_rng(0))
        assert shifted.mean(axis=0)[1] - camera.mean(axis=0)[1] == pytest.approx(0.05, abs=0.01)
    finally:
        cell.close()


@pytest.mark.slow
def test_a_remounted_camera_renders_from_its_new_pose() -> None:
    from sim.tasks.base import DEPTH_CAMERA_NAME
    from sim.workcell import Workcell

    cell = Workcell("pick_place", camera=True)
    try:
        obs = cell.reset(3, {"camera_jitter": 0.15})
        # The rendered sensor was rebuilt at the episode's mount, not the default one.
        sensor = cell.env.scene.sensors[DEPTH_CAMERA_NAME]
        rendered_eye = sensor.camera.global_pose.raw_pose[0, :3].cpu().numpy()
        assert np.allclose(rendered_eye, cell.env.camera_spec.eye, atol=1e-4)
        assert not np.allclose(rendered_eye, cell.env.mounted_camera.eye, atol=1e-2)
        camera = cell.object_points(512, source="camera", rng=np.random.default_rng(0))
        geometry = cell.object_points(512, rng=np.random.default_rng(0))
        # Both sources see the object from the same new side, in the base frame.
        assert cKDTree(geometry).query(camera)[0].mean() < 0.006
        centre = obs.objects[obs.target_object][:3]
        assert np.linalg.norm(camera.mean(axis=0)[:2] - centre[:2]) < 0.03
    finally:
        cell.close()
