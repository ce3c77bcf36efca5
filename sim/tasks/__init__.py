"""Tandem's ManiSkill tasks. Importing this package registers them with `register_env`.

Heavy (imports mani_skill); `sim.registry` names them without importing anything.
"""

from sim.tasks.insertion import InsertionEnv
from sim.tasks.pick_place import PickPlaceEnv
from sim.tasks.stack import StackEnv

__all__ = ["InsertionEnv", "PickPlaceEnv", "StackEnv"]
