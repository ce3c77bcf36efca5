"""`SwitchDetector`: the switcher as the session loop uses it, one frame at a time.

It fires on the first frame whose probability exceeds the threshold (0.9 in Neural Teleop: a
high threshold keeps it from firing while the operator merely hovers near the object) and then
stays fired until `reset()`, so a late frame can never hand control over twice.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch

from policies.clouds import fixed_size_cloud
from policies.errors import PolicyInputError
from policies.switcher.features import DEFAULT_CAMERA_POSE, build_features
from policies.switcher.model import SwitcherNet

DEFAULT_THRESHOLD = 0.9


@dataclass(frozen=True)
class SwitchDecision:
    """The detector's output for one frame."""

    frame: int  # frames seen since reset, this one included, minus one
    probability: float
    fire: bool  # True only on the frame that crossed the threshold
    switched: bool  # True from that frame on, until reset


class SwitchDetector:
    """Streaming switch detection with a trained `SwitcherNet`.

    ``step(points, joint_q, ee_pose)`` takes the object cloud (M, 3) in the robot base frame with
    an optional visibility mask, the joint positions and the end-effector pose [xyz, wxyz].
    """

    def __init__(
        self,
        model: SwitcherNet,
        version: str,
        threshold: float = DEFAULT_THRESHOLD,
        n_points: int | None = None,
        camera_pose: np.ndarray = DEFAULT_CAMERA_POSE,
    ) -> None:
        if not 0.0 < threshold < 1.0:
            raise PolicyInputError(f"threshold must be in (0, 1), got {threshold}")
        self.model = model.eval()
        self.version = version
        self.threshold = float(threshold)
        self.n_points = int(n_points if n_points is not None else model.n_points)
        self.camera_pose = camera_pose
        self.reset()

    @classmethod
    def load(
        cls, path: str | os.PathLike[str] | None = None, threshold: float = DEFAULT_THRESHOLD
    ) -> SwitchDetector:
        """A detector around the checkpoint at `path` (default: the shipped switcher)."""
        from policies.switcher.checkpoint import load_switcher

        model, checkpoint = load_switcher(path)
        return cls(model, checkpoint.version, threshold)

    def reset(self, camera_pose: np.ndarray | None = None) -> None:
        """Start a new approach: forget the frame count and whether it fired. `camera_pose`: the
        new episode's 4x4 camera pose in the base frame, if the camera moved (only a
        camera-frame model looks at it)."""
        if camera_pose is not None:
            self.camera_pose = np.asarray(camera_pose, dtype=np.float64)
        self._frame = -1
        self._fired_at: int | None = None
        self._rng = np.random.default_rng(0)  # same resampling on every replay of an episode

    @property
    def fired_at(self) -> int | None:
        """Frame at which the detector fired, or None."""
        return self._fired_at

    def probability(self, points: np.ndarray, joint_q: np.ndarray, ee_pose: np.ndarray) -> float:
        """Switch probability of one frame, without touching the streaming state."""
        cloud = (points if points.shape[0] == self.n_points
                 else fixed_size_cloud(points, self.n_points, rng=self._rng))
        features = build_features(self.model.variant, cloud, joint_q, ee_pose, self.camera_pose)
        with torch.inference_mode():
            pts = None if features.points is None else torch.from_numpy(features.points)[None]
            logit = self.model(pts, torch.from_numpy(features.vector)[None])
        return float(torch.sigmoid(logit)[0])

    def step(
        self,
        points: np.ndarray,
        joint_q: np.ndarray,
        ee_pose: np.ndarray,
        mask: np.ndarray | None = None,
    ) -> SwitchDecision:
        """Feed the next frame; returns its probability and whether control should switch now."""
        self._frame += 1
        points = np.asarray(points, dtype=np.float64)
        try:
            cloud = fixed_size_cloud(points, self.n_points, mask, self._rng)
        except PolicyInputError:
            if points.ndim == 2 and points.shape[-1] == 3:
                # The object is fully occluded or out of view: no evidence, so no switch.
                return SwitchDecision(self._frame, 0.0, False, self._fired_at is not None)
            raise
        p = self.probability(cloud, joint_q, ee_pose)
        fire = self._fired_at is None and p > self.threshold
        if fire:
            self._fired_at = self._frame
        return SwitchDecision(self._frame, p, fire, self._fired_at is not None)
