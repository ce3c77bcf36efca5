"""The workcell's fixed layout, in one place: where the robot base stands in the world.

The table top is the world's z = 0 plane and the robot faces +x. Tasks place the robot here, and
whatever needs the mounted depth camera in the robot base frame without a running simulator (the
switcher's camera-frame ablation, for recordings made before the camera pose was recorded) derives
it from here and `sim.pointcloud.DEFAULT_CAMERA` rather than keeping its own copy of the numbers.

Imports only numpy, so policies can use it without ManiSkill.
"""

from __future__ import annotations

import numpy as np

from sim.pointcloud import DEFAULT_CAMERA, CameraSpec

ROBOT_BASE_POSITION: tuple[float, float, float] = (-0.615, 0.0, 0.0)  # world frame, no rotation


def camera_in_base(camera: CameraSpec = DEFAULT_CAMERA) -> dict[str, list[float]]:
    """`camera`'s ``eye`` and the ``target`` it looks at in the robot base frame (the shape a
    recording's ``extra.camera`` entry has, `sim.workcell.Workcell.camera_in_base`)."""
    base = np.asarray(ROBOT_BASE_POSITION, dtype=np.float64)
    return {
        "eye": (np.asarray(camera.eye, dtype=np.float64) - base).tolist(),
        "target": (np.asarray(camera.target, dtype=np.float64) - base).tolist(),
    }
