"""The task policy's networks: one ensemble member (`TaskNet`) and the ensemble (`TaskEnsemble`).

A member maps the standardised inputs (the frame vector, and for points input the centred cloud
through the shared `PointNetEncoder`) to a shared feature ``z_share`` (an MLP), and from it:

- the **action chunk** (``chunk`` x (6 + n_hand), standardised): end-effector motions
  (`policies.task.arm_space`) and hand targets;
- the **hand closure** logit (the seed's gripper output);
- the **auxiliary pose** (the seed's auxiliary head): target and fixtures in the end-effector
  frame and the demonstration's final end-effector position.

With ``enhance`` (DexGrasp Copilot's arm-hand feature enhancement) ``z_share`` also goes through
an arm encoder and a hand encoder (MLPs) to ``z_arm`` and ``z_hand``; each has an auxiliary head
predicting its own part of the chunk, and the main action head reads ``[z_share, z_arm, z_hand]``
(the direct path from ``z_share`` keeps the shared context). The closure head then reads
``z_hand``: closing is the hand's business. Without it (the plain network the ablation compares
against) every head reads ``z_share``.

The ensemble holds K members trained side by side from different initialisations (and different
bootstrap weights, `policies.task.training`); the input and output statistics live in its
buffers, so a checkpoint carries its data's statistics.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.errors import PolicyConfigError, PolicyInputError
from policies.layers import MIN_STD, fit_standardisation, mlp
from policies.pointnet import PointNetEncoder
from policies.task.arm_space import MOTION_DIM
from policies.task.dataset import Samples
from policies.task.features import InputSpec


@dataclass(frozen=True)
class NetConfig:
    """Sizes of one member (the ensemble's constructor arguments, minus the data's)."""

    widths: tuple[int, ...] = (256, 256)  # shared trunk
    point_widths: tuple[int, ...] = (32, 64)  # PointNet (points input only)
    head_width: int = 128
    enhance: bool = True  # arm-hand feature enhancement
    part_width: int = 64  # z_arm and z_hand
    members: int = 5  # ensemble size
    chunk: int = 10  # steps predicted per step, executed by temporal ensembling

    def __post_init__(self) -> None:
        if min((*self.widths, *self.point_widths, self.head_width, self.part_width,
                self.members, self.chunk)) < 1 or not self.widths:
            raise PolicyConfigError(f"network sizes must be positive: {self}")


@dataclass(frozen=True)
class MemberOutput:
    """One member's standardised predictions for a batch."""

    chunk: torch.Tensor  # (B, H, 6 + n_hand)
    closure: torch.Tensor  # (B,) logit
    aux: torch.Tensor  # (B, X)
    arm_part: torch.Tensor | None = None  # (B, H, 6): the arm encoder's auxiliary head
    hand_part: torch.Tensor | None = None  # (B, H, n_hand): the hand encoder's


def _encoder(width_in: int, width: int) -> nn.Sequential:
    return nn.Sequential(mlp([width_in, width, width]), nn.ReLU())


class TaskNet(nn.Module):
    """One member: ``forward(vector (B, D), cloud (B, N, 3) | None) -> MemberOutput``."""

    def __init__(self, vector_dim: int, n_hand: int, aux_dim: int, uses_points: bool,
                 net: NetConfig) -> None:
        super().__init__()
        self.n_arm, self.n_hand, self.chunk = MOTION_DIM, n_hand, net.chunk
        action_dim = MOTION_DIM + n_hand
        self.encoder = PointNetEncoder(net.point_widths) if uses_points else None
        in_dim = vector_dim + (self.encoder.out_dim if self.encoder is not None else 0)
        self.shared = nn.Sequential(mlp([in_dim, *net.widths]), nn.ReLU())
        share = net.widths[-1]
        self.enhance = net.enhance
        if net.enhance:
            self.arm_encoder = _encoder(share, net.part_width)
            self.hand_encoder = _encoder(share, net.part_width)
            self.arm_head = nn.Linear(net.part_width, net.chunk * MOTION_DIM)
            self.hand_head = nn.Linear(net.part_width, net.chunk * n_hand)
            fused = share + 2 * net.part_width
            closure_in = net.part_width
        else:
            fused = closure_in = share
        self.action_head = mlp([fused, net.head_width, net.chunk * action_dim])
        self.closure_head = nn.Linear(closure_in, 1)
        self.aux_head = mlp([share, net.head_width // 2, aux_dim])

    def forward(self, vector: torch.Tensor, cloud: torch.Tensor | None) -> MemberOutput:
        parts = [vector]
        if self.encoder is not None:
            if cloud is None:
                raise PolicyInputError("this task policy needs the object's cloud")
            parts.append(self.encoder(cloud))
        z_share = self.shared(torch.cat(parts, dim=-1))
        b = vector.shape[0]
        if not self.enhance:
            chunk = self.action_head(z_share).view(b, self.chunk, -1)
            return MemberOutput(chunk, self.closure_head(z_share).squeeze(-1),
                                self.aux_head(z_share))
        z_arm, z_hand = self.arm_encoder(z_share), self.hand_encoder(z_share)
        fused = torch.cat([z_share, z_arm, z_hand], dim=-1)
        chunk = self.action_head(fused).view(b, self.chunk, -1)
        return MemberOutput(
            chunk, self.closure_head(z_hand).squeeze(-1), self.aux_head(z_share),
            self.arm_head(z_arm).view(b, self.chunk, self.n_arm),
            self.hand_head(z_hand).view(b, self.chunk, self.n_hand))


class TaskEnsemble(nn.Module):
    """K `TaskNet` members behind one set of input and output statistics."""

    vector_mean: torch.Tensor
    vector_std: torch.Tensor
    cloud_scale: torch.Tensor
    output_mean: torch.Tensor
    output_std: torch.Tensor
    aux_mean: torch.Tensor
    aux_std: torch.Tensor

    def __init__(self, task: str, robot: str, spec: InputSpec, aux_dim: int,
                 net: NetConfig | None = None) -> None:
        super().__init__()
        self.task, self.robot, self.spec = str(task), str(robot), spec
        self.net = net or NetConfig()
        self.aux_dim = int(aux_dim)
        self.action_dim = MOTION_DIM + spec.n_hand  # what the network predicts per step
        self.members = nn.ModuleList(
            TaskNet(spec.vector_dim, spec.n_hand, self.aux_dim, spec.uses_points, self.net)
            for _ in range(self.net.members))
        self.register_buffer("vector_mean", torch.zeros(spec.vector_dim))
        self.register_buffer("vector_std", torch.ones(spec.vector_dim))
        self.register_buffer("cloud_scale", torch.ones(()))
        self.register_buffer("output_mean", torch.zeros(self.action_dim))
        self.register_buffer("output_std", torch.ones(self.action_dim))
        self.register_buffer("aux_mean", torch.zeros(self.aux_dim))
        self.register_buffer("aux_std", torch.ones(self.aux_dim))

    # ------------------------------------------------------------------ checkpoints
    def config(self) -> dict[str, Any]:
        """Everything needed to rebuild the ensemble before loading its weights."""
        return {"task": self.task, "robot": self.robot, "inputs": self.spec.as_dict(),
                "aux_dim": self.aux_dim, "net": {
                    "widths": list(self.net.widths), "point_widths": list(self.net.point_widths),
                    "head_width": self.net.head_width, "enhance": self.net.enhance,
                    "part_width": self.net.part_width, "members": self.net.members,
                    "chunk": self.net.chunk}}

    @classmethod
    def from_config(cls, config: dict[str, Any]) -> TaskEnsemble:
        """Rebuild an ensemble from `config()` output."""
        net = dict(config["net"])
        return cls(str(config["task"]), str(config["robot"]),
                   InputSpec.from_dict(config["inputs"]), int(config["aux_dim"]),
                   NetConfig(widths=tuple(net["widths"]), point_widths=tuple(net["point_widths"]),
                             head_width=int(net["head_width"]), enhance=bool(net["enhance"]),
                             part_width=int(net["part_width"]), members=int(net["members"]),
                             chunk=int(net["chunk"])))

    # ------------------------------------------------------------------ statistics
    def fit_normalization(self, samples: Samples) -> None:
        """Input, output and auxiliary statistics from the training samples."""
        fit_standardisation(self.vector_mean, self.vector_std, samples.vectors)
        fit_standardisation(self.output_mean, self.output_std,
                            samples.chunks.reshape(-1, self.action_dim))
        fit_standardisation(self.aux_mean, self.aux_std, samples.aux)
        if samples.clouds is not None:
            centred = samples.clouds - samples.clouds.mean(axis=1, keepdims=True)
            self.cloud_scale.copy_(torch.tensor(max(float(centred.std()), MIN_STD)))

    def inputs(self, vectors: np.ndarray | torch.Tensor, clouds: np.ndarray | torch.Tensor | None
               ) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Standardised network inputs from raw vectors (B, D) and base-frame clouds (B, N, 3)."""
        v = torch.as_tensor(vectors, dtype=torch.float32)
        if v.ndim != 2 or v.shape[1] != self.spec.vector_dim:
            raise PolicyInputError(f"expected input vectors (B, {self.spec.vector_dim}), got "
                                   f"{tuple(v.shape)}")
        v = (v - self.vector_mean) / self.vector_std
        if not self.spec.uses_points:
            return v, None
        if clouds is None:
            raise PolicyInputError("this task policy needs the object's cloud")
        c = torch.as_tensor(clouds, dtype=torch.float32)
        return v, (c - c.mean(dim=1, keepdim=True)) / self.cloud_scale

    def forward(self, vector: torch.Tensor, cloud: torch.Tensor | None) -> list[MemberOutput]:
        """Every member's standardised outputs for standardised inputs (`inputs`)."""
        return [member(vector, cloud) for member in self.members]

    def raw_chunk(self, standardised: torch.Tensor) -> torch.Tensor:
        """A standardised chunk in its units (end-effector motions in m and rad, hand targets
        in rad)."""
        return standardised * self.output_std + self.output_mean

    @torch.inference_mode()
    def predict(self, vectors: np.ndarray, clouds: np.ndarray | None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per member, for raw inputs: chunks (K, B, H, 6 + n_hand) in their units, closure
        probabilities (K, B) and the same chunks standardised."""
        v, c = self.inputs(vectors, clouds)
        outputs = self(v, c)
        standard = torch.stack([o.chunk for o in outputs])
        closure = torch.sigmoid(torch.stack([o.closure for o in outputs]))
        return (self.raw_chunk(standard).numpy(), closure.numpy(), standard.numpy())


def member_parameters(ensemble: TaskEnsemble) -> Sequence[int]:
    """Trainable parameters per member (for summaries)."""
    return [sum(p.numel() for p in m.parameters()) for m in ensemble.members]
