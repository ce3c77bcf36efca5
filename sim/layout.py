"""The workcell's fixed layout, in one place: where the robot base stands in the world.

The table top is the world's z = 0 plane and the robot faces +x. Tasks place the robot here, and
whatever needs the mounted depth camera in the robot base frame without a running simulator (the
switcher's camera-frame ablation, for recordings made before the camera pose was recorded) derives
it from here and `sim.pointcloud.DEFAULT_CAMERA` rather than keeping its own copy of the numbers.

Imports no simulator (only `sim.pointcloud`'s numpy/scipy/trimesh), so policies can use it
without ManiSkill.
"""

from __future__ import annotations

import numpy as np

from sim.pointcloud import DEFAULT_CAMERA, CameraSpec, to_frame

ROBOT_BASE_POSITION: tuple[float, float, float] = (-0.615, 0.0, 0.0)  # world frame, no rotation


def camera_in_base(
    camera: CameraSpec = DEFAULT_CAMERA, T_base_world: np.ndarray | None = None
) -> dict[str, list[float]]:
    """`camera`'s ``eye`` and the ``target`` it looks at in the robot base frame (the shape a
    recording's ``extra.camera`` entry has). `T_base_world`: the 4x4 world-to-base transform of
    a running scene (`sim.workcell.Workcell.camera_in_base`); None, the robot standing at
    `ROBOT_BASE_POSITION`."""
    if T_base_world is None:
        T_base_world = np.eye(4)
        T_base_world[:3, 3] = -np.asarray(ROBOT_BASE_POSITION, dtype=np.float64)
    eye, target = to_frame(np.array([camera.eye, camera.target], dtype=np.float64), T_base_world)
    return {"eye": eye.tolist(), "target": target.tolist()}
