"""The learned hand policy: the `HandGRU` inside the shared grasp phases.

From the grasp trigger on, every step's senses go through the GRU (its memory starts empty at
each trigger, as in training) and its prediction, added to the measured angles, is the target.
Outside a grasp the phases own the hand (open posture), as for the force controller.
"""

from __future__ import annotations

import os

import numpy as np
import torch

from policies.hand.checkpoint import load_hand_policy
from policies.hand.features import sensing_features
from policies.hand.model import HandGRU
from policies.hand.phases import PhaseConfig, PhasedHandPolicy
from sim.hand_sensing import HandSensing


class LearnedHandPolicy(PhasedHandPolicy):
    """A trained `HandGRU` as a `HandPolicy`."""

    def __init__(self, model: HandGRU, version: str, robot: str = "xarm7_ability",
                 phases: PhaseConfig | None = None) -> None:
        super().__init__(robot, phases or PhaseConfig())
        self.model = model.eval()
        self._version = version
        self._state: torch.Tensor | None = None

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None, robot: str = "xarm7_ability",
             phases: PhaseConfig | None = None) -> LearnedHandPolicy:
        """The policy of the checkpoint at `path` (default: the shipped one) for `robot`; a
        `CheckpointError` naming the file and how to make it if it is missing or not for
        `robot`."""
        model, checkpoint = load_hand_policy(path, robot)
        return cls(model, checkpoint.version, robot, phases)

    @property
    def name(self) -> str:
        """``learned``."""
        return "learned"

    @property
    def version(self) -> str:
        """The checkpoint version."""
        return self._version

    def _reset_policy(self) -> None:
        self._state = None

    def _start_grip(self, sensing: HandSensing, targets: np.ndarray) -> None:
        self._state = None

    def _grip(self, sensing: HandSensing) -> np.ndarray:
        x = torch.from_numpy(sensing_features(sensing))[None, None]
        with torch.inference_mode():
            delta, self._state = self.model(x, self._state)
        return sensing.q + delta[0, 0].numpy().astype(np.float64)
