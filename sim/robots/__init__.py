"""Tandem's robots: static specs (cheap to import) and the ManiSkill agents (heavy, lazy)."""

from sim.robots.specs import ROBOT_NAMES, RobotSpec, get_robot_spec

__all__ = ["ROBOT_NAMES", "RobotSpec", "get_robot_spec"]
