"""Inference latency of the switcher and the grasp policy on this machine, against Neural
Teleop's Table V (GPU: switcher 4.09 ms, grasp policy 13.03 ms with 128 samples).

`inference_latency()` is what `tandem bench modules` includes. Each call is timed on its own,
after warm-up calls, with one torch thread (as in a session worker):

- ``switcher_step``: `SwitchDetector.step` on one frame — resample the 512-point cloud to 256,
  build the features, one network forward;
- ``grasp_propose``: `GraspPolicy.propose(points, operator_pose, k=128)` — PointNet, 128 CVAE
  decodes, table and palm-collision tests on all 128, converged IK on the nearest ones until one
  passes.

The input is a real object cloud (a can of the object set seen by the workcell's camera model,
in the robot base frame) and the robot's rest pose. Checkpoints are the shipped ones when present;
otherwise freshly initialised networks of the same shape (the cost is the same).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

from policies.runtime import limit_torch_threads

TABLE_V_MS = {"switcher_step": 4.09, "grasp_propose": 13.03}


@dataclass(frozen=True)
class LatencyFigure:
    """Per-call latency of one module."""

    module: str
    median_ms: float
    p99_ms: float
    calls: int
    target_ms: float
    weights: str  # checkpoint version, or "untrained"

    def as_dict(self) -> dict:
        """Plain data for JSON output."""
        return dict(self.__dict__)


def _time(fn: Callable[[], object], repeats: int, warmup: int) -> np.ndarray:
    for _ in range(warmup):
        fn()
    out = np.empty(repeats)
    for i in range(repeats):
        tic = time.perf_counter()
        fn()
        out[i] = (time.perf_counter() - tic) * 1000.0
    return out


def _scene() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(cloud (512, 3), joint positions (13,), palm pose (4, 4)) of a can in front of the robot."""
    from sim.objects import get_object
    from sim.objects.meshes import object_mesh, rest_height
    from sim.pointcloud import geometric_point_cloud
    from sim.robots.specs import get_robot_spec
    from sim.teleop.ik import ArmIK

    spec = get_robot_spec("xarm7_ability")
    can = get_object("cylinder_00")
    base_in_world = np.eye(4)
    base_in_world[:3, 3] = (-0.615, 0.0, 0.0)  # where every Tandem task stands the robot
    obj = np.eye(4)
    obj[:3, 3] = (-0.15, 0.05, rest_height(can))
    cloud = geometric_point_cloud(object_mesh(can), obj, np.linalg.inv(base_in_world), 512,
                                  np.random.default_rng(0))
    q = np.asarray(spec.rest_action)
    return cloud, q, ArmIK(spec).forward(q[: len(spec.arm_joint_names)])


def inference_latency(repeats: int = 200, warmup: int = 10) -> list[LatencyFigure]:
    """Median and p99 latency of the switcher step and the grasp proposal."""
    from policies.errors import CheckpointError
    from policies.geometry import matrix_to_pose7
    from policies.grasp.cvae import GraspCVAE
    from policies.grasp.hand_pose import pose_dim
    from policies.grasp.policy import GraspPolicy
    from policies.switcher.detector import SwitchDetector
    from policies.switcher.model import SwitcherNet

    limit_torch_threads(1)
    cloud, q, palm = _scene()
    ee_pose = matrix_to_pose7(palm)
    try:
        detector = SwitchDetector.load()
        switcher_weights = detector.version
    except CheckpointError:
        detector = SwitchDetector(SwitcherNet("default", len(q)), "untrained")
        switcher_weights = "untrained"
    try:
        policy = GraspPolicy.load()
        grasp_weights = policy.version
    except CheckpointError:
        policy = GraspPolicy(GraspCVAE(pose_dim(6)), "untrained")
        grasp_weights = "untrained"

    def grasp_call() -> None:
        try:
            policy.propose(cloud, palm, k=128, generator=torch.Generator().manual_seed(0))
        except Exception as exc:  # an untrained model may find nothing feasible: still timed
            from policies.errors import NoFeasibleGraspError

            if not isinstance(exc, NoFeasibleGraspError):
                raise

    figures = []
    for name, fn, weights in (
        ("switcher_step", lambda: detector.step(cloud, q, ee_pose), switcher_weights),
        ("grasp_propose", grasp_call, grasp_weights),
    ):
        ms = _time(fn, repeats, warmup)
        figures.append(LatencyFigure(
            name, float(np.median(ms)), float(np.percentile(ms, 99)), repeats, TABLE_V_MS[name],
            weights,
        ))
    return figures
