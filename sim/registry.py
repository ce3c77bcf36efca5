"""Tandem task and robot names, and the ManiSkill env ids behind them (cheap to import)."""

from __future__ import annotations

from sim.errors import UnknownTaskError
from sim.robots.specs import ROBOT_NAMES

TASK_ENV_IDS: dict[str, str] = {
    "pick_place": "TandemPickPlace-v1",
    "stack": "TandemStack-v1",
    "insertion": "TandemInsertion-v1",
}
TASK_NAMES: tuple[str, ...] = tuple(TASK_ENV_IDS)
DEFAULT_ROBOT = "xarm7_ability"


def env_id(task: str) -> str:
    """The ManiSkill env id registered for Tandem task `task`."""
    try:
        return TASK_ENV_IDS[task]
    except KeyError:
        raise UnknownTaskError(f"unknown task {task!r}; known: {', '.join(TASK_NAMES)}") from None


def list_tasks() -> tuple[str, ...]:
    """Tandem's task names."""
    return TASK_NAMES


def list_robots() -> tuple[str, ...]:
    """Tandem's robot names (every task supports every robot)."""
    return ROBOT_NAMES


def register_all() -> None:
    """Register every task (and robot agent) with ManiSkill; idempotent."""
    import sim.tasks  # noqa: F401
