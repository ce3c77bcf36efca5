"""Privileged scripted controllers that solve Tandem's tasks (feasibility proofs, baselines)."""

from sim.scripted.controller import EpisodeResult, ScriptedController, Timing, run_scripted_episode
from sim.scripted.grasps import AbilityGraspParams, AbilityTopGraspParams, Grasp

__all__ = [
    "AbilityGraspParams",
    "AbilityTopGraspParams",
    "EpisodeResult",
    "Grasp",
    "ScriptedController",
    "Timing",
    "run_scripted_episode",
]
