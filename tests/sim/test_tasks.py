"""Tasks: seeded resets, success conditions, both robots."""

from __future__ import annotations

import numpy as np
import pytest
import sapien
import torch

from sim.registry import list_robots, list_tasks

CASES = [(t, r) for t in list_tasks() for r in list_robots()]


def _layout(obs) -> dict[str, np.ndarray]:
    return {name: pose.copy() for name, pose in obs.objects.items()}


@pytest.mark.parametrize(("task", "robot"), CASES)
def test_same_seed_same_initial_state_different_seed_different(workcell, task, robot) -> None:
    cell = workcell(task, robot)
    first = cell.reset(11)
    after = [cell.step(cell.spec.rest_action) for _ in range(3)][-1]
    cell.reset(99)  # something in between, possibly another object
    again = cell.reset(11)
    assert again.target_object == first.target_object
    assert _layout(again).keys() == _layout(first).keys()
    for name in first.objects:
        assert np.array_equal(again.objects[name], first.objects[name]), name
    assert np.array_equal(again.qpos, first.qpos)
    replay = [cell.step(cell.spec.rest_action) for _ in range(3)][-1]
    assert np.array_equal(replay.qpos, after.qpos)
    other = cell.reset(12)
    moved = [
        np.linalg.norm(other.objects[n][:2] - first.objects[n][:2])
        for n in first.objects
        if n in other.objects
    ]
    assert other.target_object != first.target_object or max(moved) > 0.01


@pytest.mark.parametrize("task", list_tasks())
def test_seeds_spread_objects_over_the_workspace_and_keep_them_apart(workcell, task) -> None:
    cell = workcell(task)
    targets = []
    for seed in range(12):
        obs = cell.reset(seed)
        target = obs.objects[obs.target_object]
        fixture = next(p for n, p in obs.objects.items() if n != obs.target_object)
        assert np.linalg.norm(target[:2] - fixture[:2]) > 0.1
        assert 0.3 < np.linalg.norm(target[:2]) < 0.65  # within the arm's comfortable reach
        assert obs.failure is None and not obs.success
        targets.append(target[:2])
    assert np.ptp(np.array(targets), axis=0).min() > 0.05


def _put_target_at_goal(cell, lift: float = 0.003) -> None:
    env = cell.env
    goal = env.goal_pose_world()
    env.target.set_pose(sapien.Pose(p=list(goal.p + [0.0, 0.0, lift]), q=list(goal.q)))
    env.target.set_linear_velocity(torch.zeros(3))
    env.target.set_angular_velocity(torch.zeros(3))


@pytest.mark.parametrize("task", list_tasks())
def test_success_fires_when_the_object_rests_at_the_goal(workcell, task) -> None:
    cell = workcell(task)
    cell.reset(21)
    _put_target_at_goal(cell)
    successes = [cell.step(cell.spec.rest_action).success for _ in range(15)]
    assert successes[-1], task
    assert cell.observe().failure is None


@pytest.mark.parametrize("task", list_tasks())
def test_success_needs_the_object_at_the_goal(workcell, task) -> None:
    cell = workcell(task)
    cell.reset(21)
    env = cell.env
    goal = env.goal_pose_world()
    # Next to the goal, on the table: not a success.
    env.target.set_pose(sapien.Pose(p=[goal.p[0], goal.p[1] - 0.18, env.actor_pose_world(env.target).p[2]]))
    assert not any(cell.step(cell.spec.rest_action).success for _ in range(10))


def test_stack_is_not_solved_by_a_tipped_prism(workcell) -> None:
    cell = workcell("stack")
    cell.reset(22)
    env = cell.env
    goal = env.goal_pose_world()
    lying = sapien.Pose(p=list(goal.p + [0, 0, 0.01]), q=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    env.target.set_pose(lying)
    assert not any(cell.step(cell.spec.rest_action).success for _ in range(10))
