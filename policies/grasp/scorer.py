"""`GraspScorer`: how likely a candidate grasp is to lift the object, from what the camera saw.

The CVAE proposes grasps like the ones that lifted objects in synthesis, but a sample can fall
between the modes it learned, and a grasp that looks like a success can sit a few millimetres
from one that failed. The scorer is trained on every lift test, successes *and* failures (the
role Neural Teleop's grasp pipeline gives a learned evaluator), and `GraspPolicy` uses it as one
more feasibility test: candidates it rates below a threshold are rejected before the nearest to
the operator's hand is picked. It never chooses among the feasible ones by score.

Input per candidate: the object's cloud expressed in the candidate's palm frame (where the
object sits between palm, fingers and thumb is what decides a grasp), through a small PointNet,
joined with the candidate's pose vector relative to the cloud centroid (which carries its
orientation to gravity and the table) and finger targets. Output: a logit.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.grasp.hand_geometry import palm_frame_coordinates
from policies.grasp.hand_pose import encode_hand_poses
from policies.layers import fit_standardisation, mlp
from policies.pointnet import PointNetEncoder


def clouds_in_palm_frames(cloud: np.ndarray, wrists: np.ndarray) -> np.ndarray:
    """(N, 3) cloud (base frame) and (K, 4, 4) palm poses -> (K, N, 3) cloud in each palm frame."""
    return np.ascontiguousarray(palm_frame_coordinates(cloud, wrists).transpose(0, 2, 1))


class GraspScorer(nn.Module):
    """(B, N, 3) palm-frame clouds and (B, pose_dim) pose vectors -> (B,) success logits."""

    # Buffers (`register_buffer`): saved with the weights, set from the data, not trained.
    pose_mean: torch.Tensor
    pose_std: torch.Tensor
    point_scale: torch.Tensor

    def __init__(
        self, pose_dim: int, n_points: int = 64, point_widths: Sequence[int] = (32, 64, 128),
        hidden: Sequence[int] = (128, 64),
    ) -> None:
        super().__init__()
        self.pose_dim = int(pose_dim)
        self.n_points = int(n_points)
        self.point_widths = tuple(int(w) for w in point_widths)
        self.hidden = tuple(int(h) for h in hidden)
        self.points = PointNetEncoder(self.point_widths)
        self.head = mlp([self.points.out_dim + self.pose_dim, *self.hidden, 1])
        self.register_buffer("pose_mean", torch.zeros(self.pose_dim))
        self.register_buffer("pose_std", torch.ones(self.pose_dim))
        # Palm-frame clouds span ~0.2 m; scaled to unit-ish inputs.
        self.register_buffer("point_scale", torch.tensor(0.05))

    def config(self) -> dict[str, Any]:
        """Constructor arguments, for checkpoints."""
        return {
            "pose_dim": self.pose_dim, "n_points": self.n_points,
            "point_widths": list(self.point_widths), "hidden": list(self.hidden),
        }

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> GraspScorer:
        """Rebuild a scorer from `config()` output."""
        return cls(config["pose_dim"], config["n_points"], config["point_widths"], config["hidden"])

    def fit_normalization(self, poses: np.ndarray) -> None:
        """Pose mean/std from training data."""
        fit_standardisation(self.pose_mean, self.pose_std, poses)

    def forward(self, palm_clouds: torch.Tensor, poses: torch.Tensor) -> torch.Tensor:
        feature = self.points(palm_clouds / self.point_scale)
        normalised = (poses - self.pose_mean) / self.pose_std
        return self.head(torch.cat([feature, normalised], dim=-1))[..., 0]

    def inputs(
        self,
        cloud: np.ndarray,
        wrists: np.ndarray,
        fingers: np.ndarray,
        rng: np.random.Generator | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Network inputs for candidates (K, 4, 4) / (K, F) on one base-frame cloud (M, 3):
        `n_points` of the cloud (a fixed subsample) in each palm frame, and the pose vectors."""
        cloud = np.asarray(cloud, dtype=np.float64)
        rng = rng if rng is not None else np.random.default_rng(0)
        if len(cloud) > self.n_points:
            cloud = cloud[rng.choice(len(cloud), self.n_points, replace=False)]
        palm = clouds_in_palm_frames(cloud, wrists).astype(np.float32)
        centroid = np.broadcast_to(cloud.mean(axis=0), (len(wrists), 3))
        poses = encode_hand_poses(wrists, fingers, centroid).astype(np.float32)
        return torch.from_numpy(palm), torch.from_numpy(poses)

    @torch.inference_mode()
    def probability(self, cloud: np.ndarray, wrists: np.ndarray, fingers: np.ndarray) -> np.ndarray:
        """(K,) estimated lift probability of each candidate on the base-frame cloud (M, 3)."""
        if len(wrists) == 0:
            return np.zeros(0)
        palm, poses = self.inputs(cloud, wrists, fingers)
        return torch.sigmoid(self(palm, poses)).numpy().astype(np.float64)
