"""Workcell façade: validation, observation frames, NaN guard, save/restore, point clouds."""

from __future__ import annotations

import numpy as np
import pytest
import sapien
import torch

from sim.errors import (
    InvalidActionError,
    InvalidStateError,
    NonFiniteStateError,
    SimError,
    UnknownTaskError,
    WorkcellClosedError,
)
from sim.layout import camera_in_base
from sim.objects import objects_in_split


def _teleport(cell, actor, position) -> None:
    actor.set_pose(sapien.Pose(p=list(position)))
    actor.set_linear_velocity(torch.zeros(3))
    actor.set_angular_velocity(torch.zeros(3))


def test_action_shape_and_finiteness_are_checked(workcell) -> None:
    cell = workcell("pick_place")
    cell.reset(0)
    with pytest.raises(InvalidActionError, match=r"\(13,\)"):
        cell.step(np.zeros(12))
    bad = cell.spec.rest_action.copy()
    bad[3] = np.nan
    with pytest.raises(InvalidActionError):
        cell.step(bad)
    obs = cell.step(cell.spec.rest_action)
    assert obs.step == 1 and obs.sim_time == pytest.approx(1 / cell.control_hz)


def test_out_of_range_targets_are_clipped_to_the_joint_limits(workcell) -> None:
    cell = workcell("pick_place")
    cell.reset(0)
    action = cell.spec.rest_action.copy()
    action[7:] = 100.0  # far beyond every hand joint's upper limit
    cell.step(action)
    robot = cell.env.agent.robot
    names = [j.name for j in robot.get_active_joints()]
    targets = robot.get_drive_targets()[0].numpy()
    for name, upper in zip(cell.spec.hand_joint_names, cell.spec.hand_upper, strict=True):
        assert targets[names.index(name)] == pytest.approx(upper, abs=1e-5)
    # Coupled finger joints follow q2 = 1.0585 q1 + 0.7235, clipped to their own limit.
    limits = robot.get_qlimits()[0].numpy()
    for coupled in cell.spec.coupled_joints:
        i, d = names.index(coupled.name), names.index(coupled.driver)
        expected = min(coupled.multiplier * targets[d] + coupled.offset, limits[i, 1])
        assert targets[i] == pytest.approx(expected, abs=1e-5)


@pytest.mark.parametrize("robot", ["xarm7_ability", "panda"])
def test_observation_is_in_the_robot_base_frame(workcell, robot: str) -> None:
    from sim.teleop.ik import ArmIK

    cell = workcell("pick_place", robot)
    obs = cell.reset(1)
    spec = cell.spec
    assert obs.qpos.shape == obs.qvel.shape == (len(obs.joint_names),)
    assert [obs.joint_names.index(n) for n in spec.arm_joint_names]
    assert np.allclose(obs.arm_q, spec.rest_arm_q, atol=1e-4)
    assert np.allclose(obs.hand_q, spec.rest_hand_q, atol=1e-4)
    # EE pose against forward kinematics of the URDF (Pinocchio, base frame).
    fk = ArmIK.for_robot(robot).forward(obs.arm_q)
    assert np.allclose(obs.ee_pose[:3], fk[:3, 3], atol=1e-3)
    assert np.linalg.norm(obs.ee_pose[3:]) == pytest.approx(1.0)
    # Objects: world pose minus the robot's base position (the base is not rotated).
    base = cell.base_pose_world
    world = cell.env.actor_pose_world(cell.env.target).p
    assert np.allclose(obs.objects[obs.target_object][:3], world - base[:3], atol=1e-6)
    assert set(obs.objects) == {obs.target_object, "box"}
    assert obs.goal_pose is not None and obs.success is False and obs.failure is None


def test_failure_signals_name_their_reason(workcell) -> None:
    cell = workcell("pick_place")
    cell.reset(2)
    env = cell.env
    _teleport(cell, env.target, [0.6, 0.0, 0.05])  # beyond the reach radius, on the floor side
    obs = cell.step(cell.spec.rest_action)
    assert obs.failure == "object_out_of_reach"
    cell.reset(2)
    _teleport(cell, env.target, [0.55, 0.0, -0.2])  # past the table's front edge
    obs = cell.step(cell.spec.rest_action)
    assert obs.failure == "object_fell_off_table" and not obs.success
    cell.reset(2)
    assert cell.observe().failure is None


def test_non_finite_state_raises_and_blocks_until_reset(workcell) -> None:
    cell = workcell("stack")
    cell.reset(0)
    robot = cell.env.agent.robot
    qvel = robot.get_qvel()
    qvel[0, 2] = float("nan")
    robot.set_qvel(qvel)
    with pytest.raises(NonFiniteStateError):
        cell.step(cell.spec.rest_action)
    with pytest.raises(NonFiniteStateError, match="reset or restore"):
        cell.step(cell.spec.rest_action)
    obs = cell.reset(0)
    assert np.all(np.isfinite(obs.qpos))
    cell.step(cell.spec.rest_action)


def _random_walk(cell, steps: int, rng: np.random.Generator) -> list[np.ndarray]:
    actions = []
    action = cell.spec.rest_action.copy()
    for _ in range(steps):
        action = np.clip(action + rng.normal(0, 0.03, action.shape),
                         cell.spec.action_lower, cell.spec.action_upper)
        actions.append(action.copy())
    return actions


@pytest.mark.parametrize(("task", "robot"), [("pick_place", "xarm7_ability"), ("stack", "panda")])
def test_restore_reproduces_the_next_steps_exactly(workcell, task: str, robot: str) -> None:
    cell = workcell(task, robot)
    cell.reset(3)
    rng = np.random.default_rng(0)
    for action in _random_walk(cell, 20, rng):
        cell.step(action)
    state = cell.save_state()
    future = _random_walk(cell, 8, rng)
    first = [cell.step(a) for a in future]
    cell.restore_state(state)
    assert cell.observe().step == state["step"]
    second = [cell.step(a) for a in future]
    for a, b in zip(first, second, strict=True):
        assert a.step == b.step
        assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.qvel, b.qvel)
        for name in a.objects:
            assert np.array_equal(a.objects[name], b.objects[name])
    # The snapshot is a deep copy: stepping did not change it, restoring twice works too.
    cell.restore_state(state)
    assert np.array_equal(cell.step(future[0]).qpos, first[0].qpos)


def test_sim_state_reads_without_touching_the_simulation(workcell) -> None:
    """What the recorder stores every step: the same state `save_state` snapshots, read only."""
    cell = workcell("pick_place")
    actions = _random_walk(cell, 12, np.random.default_rng(1))
    cell.reset(5)
    plain = [cell.step(a).qpos for a in actions]
    cell.reset(5)
    read = []
    for a in actions:
        state = cell.sim_state()
        read.append(cell.step(a).qpos)
    # Reading every step leaves the trajectory bit-identical to never reading.
    assert all(np.array_equal(x, y) for x, y in zip(plain, read, strict=True))
    current = cell.sim_state()
    snapshot = cell.save_state()["sim"]  # reads first, then writes back (see its docstring)
    assert state.keys() == snapshot.keys() == current.keys()
    for key in snapshot:
        for name in snapshot[key]:
            assert np.array_equal(snapshot[key][name], current[key][name])


def test_restore_rebuilds_the_scene_for_another_object(workcell) -> None:
    cell = workcell("pick_place")
    obs = cell.reset(4, {"object_id": "box_00"})
    state = cell.save_state()
    cell.reset(4, {"object_id": "cylinder_00"})
    cell.restore_state(state)
    restored = cell.observe()
    assert restored.target_object == "box_00"
    assert np.allclose(restored.objects["box_00"], obs.objects["box_00"])


def test_restore_rejects_foreign_states(workcell) -> None:
    cell = workcell("pick_place")
    cell.reset(0)
    state = workcell("stack").save_state()
    with pytest.raises(InvalidStateError, match="stack"):
        cell.restore_state(state)
    with pytest.raises(InvalidStateError):
        cell.restore_state({"format": 99})


def test_object_options_choose_split_or_object(workcell) -> None:
    cell = workcell("pick_place")
    held_out = {o.object_id for o in objects_in_split("held_out")}
    drawn = {cell.reset(s, {"object_split": "held_out"}).target_object for s in range(6)}
    assert drawn <= held_out
    assert cell.reset(0, {"object_id": "sphere_01"}).target_object == "sphere_01"
    with pytest.raises(SimError, match="cylinder"):
        workcell("insertion").reset(0, {"object_id": "box_00"})


def test_object_points_lie_on_the_target_in_the_base_frame(workcell) -> None:
    from sim.objects.meshes import footprint_radius, rest_height

    cell = workcell("insertion")
    obs = cell.reset(5)
    spec = cell.env.target_spec
    points = cell.object_points(256, rng=np.random.default_rng(0))
    assert points.shape == (256, 3) and points.dtype == np.float32
    local = points - obs.objects[obs.target_object][:3]
    # A can: every point within its radius and height (plus a few mm of depth noise).
    assert np.linalg.norm(local[:, :2], axis=1).max() < footprint_radius(spec) + 0.01
    assert np.abs(local[:, 2]).max() < rest_height(spec) + 0.01
    # Only the side facing the camera is seen: points lie towards the camera from the centre.
    eye = np.asarray(cell.env.camera_spec.eye) - cell.base_pose_world[:3]
    towards_camera = eye - obs.objects[obs.target_object][:3]
    assert np.mean(local @ towards_camera > -0.005) > 0.95
    with pytest.raises(SimError, match="camera=True"):
        cell.object_points(16, source="camera")
    with pytest.raises(SimError, match="unknown point source"):
        cell.object_points(16, source="lidar")


def test_camera_jitter_remounts_the_camera_per_seed_and_nothing_else(workcell) -> None:
    cell = workcell("pick_place")
    fixed_obs = cell.reset(7)
    fixed = cell.camera_in_base()
    # The mount in the base frame: the world mount shifted by the robot base.
    mount = np.asarray(cell.env.mounted_camera.eye)
    assert np.allclose(fixed["eye"], mount - cell.base_pose_world[:3])
    # ...which is what code without a simulator reads from the layout (the switcher's default).
    assert np.allclose(fixed["eye"], camera_in_base()["eye"])
    assert np.allclose(fixed["target"], camera_in_base()["target"])
    moved_obs = cell.reset(7, {"camera_jitter": 0.15})
    moved = cell.camera_in_base()
    offset = np.asarray(moved["eye"]) - np.asarray(fixed["eye"])
    assert 0.0 < np.abs(offset).max() <= 0.15
    assert np.abs(np.asarray(moved["target"]) - np.asarray(fixed["target"])).max() <= 0.075
    # The object and its placement come from their own streams: jitter does not move them.
    target = fixed_obs.target_object
    assert moved_obs.target_object == target
    assert np.allclose(moved_obs.objects[target], fixed_obs.objects[target], atol=1e-5)
    # The cloud is still in the base frame, seen from the new side.
    points = cell.object_points(128, rng=np.random.default_rng(0))
    assert np.linalg.norm(points.mean(axis=0) - moved_obs.objects[target][:3]) < 0.05
    cell.reset(7, {"camera_jitter": 0.15})
    assert cell.camera_in_base() == moved  # same seed, same mount
    cell.reset(8, {"camera_jitter": 0.15})
    assert cell.camera_in_base() != moved
    cell.reset(7)
    assert cell.camera_in_base() == fixed  # without jitter it is back on its mount
    for bad in (0.5, -0.1, "far"):
        with pytest.raises(SimError, match="camera_jitter"):
            cell.reset(7, {"camera_jitter": bad})


def test_closed_workcell_and_unknown_task() -> None:
    from sim.workcell import Workcell

    with pytest.raises(UnknownTaskError):
        Workcell("juggle")
    cell = Workcell("stack", "panda")
    cell.close()
    cell.close()  # idempotent
    with pytest.raises(WorkcellClosedError):
        cell.reset(0)
