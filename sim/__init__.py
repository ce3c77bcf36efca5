"""Simulated workcells: ManiSkill tasks, robots, object sets, point clouds and teleop kinematics.

Importing this package is cheap on purpose: the server imports it in processes that never step
physics, so ManiSkill, SAPIEN and torch are imported only by the modules that need them
(`sim.workcell`, `sim.tasks`, `sim.robots.agents`).
"""

from sim.errors import SimError

__all__ = ["SimError"]
