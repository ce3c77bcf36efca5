"""Grasp planners: what the grasp controller executes, chosen once at hand-over.

Two planners share one interface so that the same steppable controller runs both: the CVAE
grasp policy (`policies.grasp.policy.GraspPolicy`, K samples, nearest feasible to the operator's
hand) and the top-down heuristic (`policies.grasp.heuristic`), which needs no checkpoint and is
what the tests use while no trained grasp checkpoint ships.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from policies.geometry import matrix_to_quat_wxyz
from policies.grasp.hand_pose import HandPose
from policies.grasp.heuristic import top_down_grasp
from policies.grasp.policy import GraspPolicy

DEFAULT_SAMPLES = 128


@dataclass(frozen=True)
class PlannedGrasp:
    grasp: HandPose
    seconds: float
    details: dict[str, float | int]

    def as_vector(self) -> np.ndarray:
        """The grasp as the recording's ``policy_proposal``: palm xyz, palm wxyz, fingers."""
        wrist = self.grasp.wrist
        return np.concatenate([wrist[:3, 3], matrix_to_quat_wxyz(wrist[:3, :3]),
                               np.asarray(self.grasp.fingers, dtype=np.float64)])


class GraspPlanner(Protocol):
    version: str

    def plan(self, points: np.ndarray, operator_palm: np.ndarray, arm_q: np.ndarray
             ) -> PlannedGrasp:
        """A grasp for the object cloud `points` (M, 3, robot base frame) near the operator's
        palm pose (4x4). Raises `policies.errors.NoFeasibleGraspError` when there is none."""
        ...


class CvaeGraspPlanner:
    def __init__(self, policy: GraspPolicy, samples: int = DEFAULT_SAMPLES) -> None:
        self.policy = policy
        self.samples = samples
        self.version = policy.version

    def plan(self, points: np.ndarray, operator_palm: np.ndarray, arm_q: np.ndarray
             ) -> PlannedGrasp:
        proposal = self.policy.propose(points, operator_palm, k=self.samples, arm_q=arm_q)
        return PlannedGrasp(proposal.grasp, proposal.seconds, {
            "sampled": proposal.n_sampled, "rejected_table": proposal.n_rejected_table,
            "rejected_collision": proposal.n_rejected_collision,
            "ik_checked": proposal.n_ik_checked, "distance": proposal.distance})


class HeuristicGraspPlanner:
    version = "heuristic:top_down"

    def plan(self, points: np.ndarray, operator_palm: np.ndarray, arm_q: np.ndarray
             ) -> PlannedGrasp:
        started = time.perf_counter()
        grasp = top_down_grasp(np.asarray(points, dtype=np.float64))
        return PlannedGrasp(grasp, time.perf_counter() - started, {})
