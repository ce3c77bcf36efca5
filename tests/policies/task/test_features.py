"""What the task policy sees: the input vector, the choice of object input, the refusals."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from policies.errors import PolicyInputError
from policies.task.features import (
    InputSpec,
    centred,
    fixtures_of,
    frame_vector,
    input_spec_for,
)
from tests.policies.task.tiny_data import N_ARM, N_HAND, tiny_demonstration


def _frame():
    return tiny_demonstration(np.random.default_rng(0), "f", steps=2).frames[0]


def test_the_vector_holds_robot_target_fixtures_and_relative_positions() -> None:
    frame = _frame()
    pose = InputSpec(N_ARM, N_HAND, "pose", ("box",))
    vector = frame_vector(frame, pose)
    # robot (joints, end effector, targets in force), target pose and relative, box
    assert vector.shape == (pose.vector_dim,) == (2 * (7 + 6) + 9 + 9 + 3 + 9 + 6,)
    target, ee = frame.objects["cube"][:3], frame.ee_pose[:3]
    start = 2 * (N_ARM + N_HAND) + 9 + 9
    np.testing.assert_allclose(vector[start:start + 3], target - ee, atol=1e-6)  # upright ee
    assert np.all(vector[N_ARM + N_HAND + 9:][:N_ARM] == 0.0)  # no command yet: the joints
    commanded = replace(frame, command=np.concatenate([frame.arm_q + 0.1, frame.hand_q]))
    lag = frame_vector(commanded, pose)[N_ARM + N_HAND + 9:][:N_ARM]
    np.testing.assert_allclose(lag, 0.1, atol=1e-6)
    points = replace(pose, object_input="points")
    cloud = np.asarray(frame.points)[:64]
    with pytest.raises(PolicyInputError, match="needs the object's cloud"):
        frame_vector(frame, points)
    with_cloud = frame_vector(frame, points, cloud)
    assert with_cloud.shape == (points.vector_dim,) == (pose.vector_dim - 6,)
    centroid = with_cloud[2 * (N_ARM + N_HAND) + 9:][:3]
    np.testing.assert_allclose(centroid, cloud.mean(axis=0), atol=1e-6)
    assert np.allclose(centred(cloud).mean(axis=0), 0.0, atol=1e-6)


def test_another_scene_or_robot_is_refused() -> None:
    frame = _frame()
    spec = InputSpec(N_ARM, N_HAND, "pose", ("base_block",))
    with pytest.raises(PolicyInputError, match="fixtures"):
        frame_vector(frame, spec)
    with pytest.raises(PolicyInputError, match="arm and"):
        frame_vector(frame, InputSpec(N_ARM, 1, "pose", fixtures_of(frame)))
    broken = replace(frame, arm_q=np.full(N_ARM, np.nan))
    with pytest.raises(PolicyInputError, match="non-finite"):
        frame_vector(broken, InputSpec(N_ARM, N_HAND, "pose", ("box",)))


def test_auto_takes_points_only_when_the_data_holds_clouds() -> None:
    rng = np.random.default_rng(1)
    with_points = tiny_demonstration(rng, "a").frames
    without = tiny_demonstration(rng, "b", points=False).frames
    assert input_spec_for(with_points, N_ARM, N_HAND, "auto", 32).object_input == "points"
    assert input_spec_for(with_points + without, N_ARM, N_HAND, "auto", 32).object_input == "pose"
    assert input_spec_for(with_points, N_ARM, N_HAND, "pose", 32).object_input == "pose"
    assert InputSpec.from_dict(InputSpec(N_ARM, N_HAND, "points", ("box",)).as_dict()) == (
        InputSpec(N_ARM, N_HAND, "points", ("box",)))
