"""Scene: the observation and the object's cloud, shared by the loop, the recording and the
policies, on the real simulator."""

from __future__ import annotations

import numpy as np
import pytest

from server.worker.scene import Capture, Scene, SceneNotReset
from sim.workcell import Workcell


def test_policies_reuse_the_recordings_cloud_and_else_look_for_themselves(pick_place: Workcell
                                                                          ) -> None:
    scene = Scene(pick_place, policy_points=48)
    with pytest.raises(SceneNotReset):
        scene.obs  # noqa: B018 - the build step resets it first
    scene.reset(4, {})
    looked = scene.policy_points()
    assert looked is not None and looked.shape == (48, 3)
    recorded = np.zeros((16, 3), dtype=np.float32)
    scene.captured = Capture(points=recorded)
    assert scene.policy_points() is recorded  # no second render of the same observation

