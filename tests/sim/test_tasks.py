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
    on_table = env.actor_pose_world(env.target).p[2]
    env.target.set_pose(sapien.Pose(p=[goal.p[0], goal.p[1] - 0.18, on_table]))
    assert not any(cell.step(cell.spec.rest_action).success for _ in range(10))


def test_stack_is_not_solved_by_a_tipped_prism(workcell) -> None:
    cell = workcell("stack")
    cell.reset(22)
    env = cell.env
    goal = env.goal_pose_world()
    lying = sapien.Pose(p=list(goal.p + [0, 0, 0.01]),
                        q=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0])
    env.target.set_pose(lying)
    assert not any(cell.step(cell.spec.rest_action).success for _ in range(10))


@pytest.mark.parametrize("task", list_tasks())
def test_success_waits_for_the_goal_to_hold_and_the_count_is_env_state(workcell, task) -> None:
    cell = workcell(task)
    cell.reset(21)
    env = cell.env
    _put_target_at_goal(cell)
    held, success = [], []
    for _ in range(20):
        success.append(cell.step(cell.spec.rest_action).success)
        held.append(env.goal_held_steps)
    first = success.index(True)
    # Success on the step the goal has held for SUCCESS_HOLD_S, not on the first step it holds.
    assert env.success_hold_steps == 5  # 0.25 s at 20 Hz
    assert held[first] == env.success_hold_steps and held[first - 1] == env.success_hold_steps - 1
    assert all(success[first:])

    # The count travels with the env state, so a replay that sets a recorded state sets it too.
    state = env.get_state_dict()
    assert float(state["task"]["goal_held_steps"][0, 0]) == held[-1]
    cell.reset(21)
    assert env.goal_held_steps == 0 and not cell.observe().success
    env.set_state_dict(state)
    assert env.goal_held_steps == held[-1]
    assert cell.step(cell.spec.rest_action).success  # holding on from the restored count
    # A state recorded before the task had its own state leaves the count alone.
    env.set_state_dict({k: v for k, v in state.items() if k != "task"})
    assert env.goal_held_steps == held[-1] + 1


@pytest.mark.parametrize("task", list_tasks())
def test_every_robot_by_name_or_agent_uid_builds_tandems_agent_without_warning(task) -> None:
    """ManiSkill warns unless `robot_uids` is in SUPPORTED_ROBOTS; a Tandem robot name is also
    the uid of ManiSkill's own robot, which it would build instead of Tandem's."""
    import logging

    import gymnasium as gym
    from mani_skill.utils.logging_utils import logger

    from sim.registry import env_id, register_all
    from sim.robots.specs import get_robot_spec

    register_all()
    records: list[logging.LogRecord] = []
    handler = logging.Handler()
    handler.emit = records.append  # type: ignore[method-assign]
    logger.addHandler(handler)  # ManiSkill's logger does not propagate to pytest's caplog
    try:
        for robot in list_robots():
            spec = get_robot_spec(robot)
            for robot_uids in (robot, spec.agent_uid):
                env = gym.make(env_id(task), robot_uids=robot_uids, obs_mode="none",
                               reward_mode="none", render_backend="none")
                try:
                    assert env.unwrapped.agent.uid == spec.agent_uid, robot_uids
                    assert env.unwrapped.robot_uids == spec.agent_uid
                    env.reset(seed=0)
                finally:
                    env.close()
    finally:
        logger.removeHandler(handler)
    unsupported = [r.getMessage() for r in records if "supported robots" in r.getMessage()]
    assert not unsupported, unsupported


@pytest.mark.parametrize("task", list_tasks())
def test_the_last_step_of_the_hold_is_judged_on_the_pose(workcell, task) -> None:
    """The steps before the last must be settled (still, let go); the last needs the pose only,
    the one part of the verdict a replay from a recorded state reproduces (see evaluate())."""
    hold = workcell(task).env.success_hold_steps

    def spun_after(held: int) -> tuple[bool, bool]:
        """Settle at the goal for ``held`` steps, then spin the target in place about the
        vertical for a step: (success on that step, whether the target was still moving)."""
        cell = workcell(task)
        cell.reset(21)
        _put_target_at_goal(cell)
        env = cell.env
        while env.goal_held_steps < held:
            assert not cell.step(cell.spec.rest_action).success
        env.target.set_angular_velocity(torch.tensor([0.0, 0.0, 60.0]))
        success = cell.step(cell.spec.rest_action).success
        return success, not env.is_static(env.target)

    assert spun_after(hold - 1) == (True, True)  # the last step: moving, still at the goal
    assert spun_after(hold - 2) == (False, True)  # the one before: the hold starts again
