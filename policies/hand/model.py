"""`HandGRU`: a small recurrent network over the hand's senses -> finger joint targets.

A GRU reads one feature vector per control step (`policies.hand.features`: joint angles,
efforts, fingertip forces) from the grasp trigger on and predicts each step's targets relative
to the measured angles. Recurrence is what lets it tell a finger that stopped on an object
from one that has not started moving, and a grip that is building from one that is slipping.
Input and output standardisation live in buffers, so a checkpoint carries its data's statistics.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from policies.errors import PolicyConfigError
from policies.layers import fit_standardisation


class HandGRU(nn.Module):
    """``forward(features (B, T, D), state) -> (targets - q (B, T, H), state)``."""

    input_mean: torch.Tensor
    input_std: torch.Tensor
    output_mean: torch.Tensor
    output_std: torch.Tensor

    def __init__(self, input_dim: int, output_dim: int, hidden: int = 64, layers: int = 1,
                 robot: str = "xarm7_ability") -> None:
        super().__init__()
        if min(input_dim, output_dim, hidden, layers) < 1:
            raise PolicyConfigError(f"sizes must be positive: input {input_dim}, output "
                                    f"{output_dim}, hidden {hidden}, layers {layers}")
        self.input_dim, self.output_dim = int(input_dim), int(output_dim)
        self.hidden, self.layers, self.robot = int(hidden), int(layers), str(robot)
        self.gru = nn.GRU(self.input_dim, self.hidden, self.layers, batch_first=True)
        self.head = nn.Linear(self.hidden, self.output_dim)
        self.register_buffer("input_mean", torch.zeros(self.input_dim))
        self.register_buffer("input_std", torch.ones(self.input_dim))
        self.register_buffer("output_mean", torch.zeros(self.output_dim))
        self.register_buffer("output_std", torch.ones(self.output_dim))

    def config(self) -> dict[str, Any]:
        """Constructor arguments, for checkpoints (the robot is checked on load)."""
        return {"input_dim": self.input_dim, "output_dim": self.output_dim,
                "hidden": self.hidden, "layers": self.layers, "robot": self.robot}

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> HandGRU:
        """Rebuild a network from `config()` output."""
        return cls(int(config["input_dim"]), int(config["output_dim"]), int(config["hidden"]),
                   int(config["layers"]), str(config["robot"]))

    def fit_normalization(self, inputs: np.ndarray, outputs: np.ndarray) -> None:
        """Input and output statistics from training steps: (S, D) and (S, H)."""
        fit_standardisation(self.input_mean, self.input_std, inputs)
        fit_standardisation(self.output_mean, self.output_std, outputs)

    def forward(self, features: torch.Tensor, state: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor]:
        hidden, state = self.gru((features - self.input_mean) / self.input_std, state)
        return self.head(hidden) * self.output_std + self.output_mean, state

    def normalized_error(self, prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
        """Per-element squared error in output-standard units (what training minimises)."""
        return ((prediction - target) / self.output_std) ** 2
