"""Privileged scripted controllers that solve Tandem's tasks (feasibility proofs, baselines)."""

from sim.scripted.controller import EpisodeResult, ScriptedController, Timing, run_scripted_episode
from sim.scripted.grasps import AbilityGraspParams, Grasp

__all__ = [
    "AbilityGraspParams",
    "EpisodeResult",
    "Grasp",
    "ScriptedController",
    "Timing",
    "run_scripted_episode",
]
