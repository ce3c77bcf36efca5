"""The task, robot and mode names the API accepts (cheap: no simulator import)."""

from __future__ import annotations

from sim.registry import DEFAULT_ROBOT, list_robots, list_tasks
from sim.robots.specs import get_robot_spec

TASKS: tuple[str, ...] = list_tasks()
ROBOTS: tuple[str, ...] = list_robots()

__all__ = ["DEFAULT_ROBOT", "ROBOTS", "TASKS", "action_joint_names", "control_hz"]


def control_hz(robot: str) -> float:
    """The control rate of `robot`'s tasks (the session loop runs at it)."""
    return get_robot_spec(robot).control_hz


def action_joint_names(robot: str) -> list[str]:
    """The joints `state.qpos` reports, in action order (arm, then hand/gripper)."""
    return list(get_robot_spec(robot).action_joint_names)
