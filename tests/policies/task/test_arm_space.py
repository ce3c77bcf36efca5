"""End-effector motions, and executing chunks by temporal ensembling."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from policies.task.arm_space import ArmSpace, apply_motion, mean_pose, motion_between
from policies.task.chunking import TemporalEnsemble
from tests.policies.task.tiny_data import SPEC


def test_a_motion_takes_one_pose_to_the_other_and_back(arm: ArmSpace) -> None:
    rest = np.asarray(SPEC.rest_arm_q)
    moved = rest + np.array([0.1, -0.05, 0.0, 0.1, 0.0, -0.1, 0.2])
    motion = arm.motions(rest, moved)
    assert motion.shape == (6,)
    np.testing.assert_allclose(arm.target_pose(rest, motion), arm.poses(moved), atol=1e-9)
    np.testing.assert_allclose(motion_between(arm.poses(rest), arm.poses(rest)), 0.0, atol=1e-9)


def test_the_ik_step_moves_the_arm_towards_the_pose_within_its_velocity_limit(arm) -> None:
    rest = np.asarray(SPEC.rest_arm_q)
    target = apply_motion(arm.poses(rest), np.array([0.01, 0.0, -0.01, 0.0, 0.0, 0.0]))
    q = arm.joints_towards(rest, target)
    before = np.linalg.norm(arm.poses(rest)[:3, 3] - target[:3, 3])
    assert np.linalg.norm(arm.poses(q)[:3, 3] - target[:3, 3]) < 0.2 * before
    assert np.all(np.abs(q - rest) <= np.asarray(SPEC.arm_velocity_limit) * SPEC.control_dt + 1e-9)
    assert np.all(np.isnan(arm.joints_towards(np.full(7, np.nan), target)))  # no crash


def test_the_mean_pose_averages_positions_and_rotations() -> None:
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[1, :3, 3] = [0.2, 0.0, 0.0]
    poses[1, :3, :3] = Rotation.from_rotvec([0.0, 0.0, 0.4]).as_matrix()
    mean = mean_pose(poses, np.ones(2))
    np.testing.assert_allclose(mean[:3, 3], [0.1, 0.0, 0.0])
    angle = Rotation.from_matrix(mean[:3, :3]).as_rotvec()
    np.testing.assert_allclose(angle, [0.0, 0.0, 0.2], atol=1e-9)


def test_temporal_ensembling_averages_every_plan_that_covers_the_step() -> None:
    plans = TemporalEnsemble(chunk=3, decay=0.0)
    rows, weights = plans.step(np.array([[0.0], [1.0], [2.0]]))
    assert rows.tolist() == [[0.0]] and weights.tolist() == [1.0]
    rows, _ = plans.step(np.array([[10.0], [11.0], [12.0]]))
    assert rows.ravel().tolist() == [1.0, 10.0]  # the old plan's second step, the new's first
    plans.step(np.array([[20.0], [21.0], [22.0]]))
    rows, weights = plans.step(np.array([[30.0], [31.0], [32.0]]))
    assert rows.ravel().tolist() == [12.0, 21.0, 30.0] and len(weights) == 3  # the oldest gone
    plans.reset()
    assert plans.step(np.array([[5.0], [6.0], [7.0]]))[0].ravel().tolist() == [5.0]
