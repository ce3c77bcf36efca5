"""The task policy's loss terms, each switchable: the VR-imitation seed's set, plus the arm/hand
auxiliary terms of the feature enhancement.

Every term is computed per sample (so the ensemble's bootstrap weights can weigh samples) and
in the outputs' standard units unless its unit matters:

- ``l1``, ``l2``: absolute and squared error of the action chunk (the seed's eq. 6 and 7);
- ``direction``: 1 - cos of the angle between the predicted and the demonstrated arm motion:
  the end effector's translation (m, over the chunk's steps; the seed's motion direction, on
  the part of the motion with one unit). The seed minimises the angle itself (arccos), whose
  gradient is infinite at perfect alignment; 1 - cos has the same minimum and a finite gradient.
  Steps where the demonstration barely moves the hand (< `STILL_M`) have no direction to match
  and are left out;
- ``closure``: the hand-closure cross-entropy (the seed's gripper term, eq. 11) on the closed
  label of `policies.task.closure`;
- ``aux_pose``: squared error of the auxiliary pose head (the seed's eq. 9);
- ``parts``: the enhancement's arm and hand heads, L1 + L2 on their own parts of the chunk
  (DexGrasp Copilot's eq. 5-6); a plain network has no such heads and the term is 0;
- ``dagger`` (off by default): on a human step whose recording holds the policy's proposal (the
  DAgger label: what the policy that ran would have done there), a hinge that the new
  prediction's next step be at least as close (L1, standard units) to the human's action as
  that proposal was: ``max(0, |pred - human| - |proposal - human|)``. Where the old policy
  already agreed with the human it asks nothing; where the human corrected it, the prediction
  is pushed past the old policy's mistake. 0 on steps without a proposal.

A weight of 0 switches a term off (`LossConfig.without`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace

import torch
import torch.nn.functional as F

from policies.errors import PolicyConfigError
from policies.task.arm_space import MOTION_DIM
from policies.task.constants import TERMS
from policies.task.model import MemberOutput

STILL_M = 5e-4
"""End-effector translation (m) below which a demonstrated motion has no direction: an operator
holding still drifts by well under half a millimetre per step, a reach moves 5-15 mm."""


@dataclass(frozen=True)
class LossConfig:
    """Weight of each term; 0 switches it off."""

    l1: float = 1.0
    l2: float = 1.0
    direction: float = 0.5
    closure: float = 0.2
    aux_pose: float = 0.2
    parts: float = 0.5
    dagger: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            if not getattr(self, f.name) >= 0.0:
                raise PolicyConfigError(f"loss weight {f.name} must be >= 0, got "
                                        f"{getattr(self, f.name)}")
        if self.l1 == self.l2 == self.direction == 0.0:
            raise PolicyConfigError("at least one of l1, l2 and direction must train the action")

    def without(self, *terms: str) -> LossConfig:
        """This config with `terms` switched off."""
        unknown = set(terms) - set(TERMS)
        if unknown:
            raise PolicyConfigError(f"unknown loss term(s) {sorted(unknown)}; terms: {TERMS}")
        return replace(self, **{t: 0.0 for t in terms})

    def active(self) -> tuple[str, ...]:
        """The terms with a non-zero weight."""
        return tuple(t for t, w in asdict(self).items() if w > 0.0)


@dataclass(frozen=True)
class Targets:
    """A batch's targets: standardised chunks and aux, raw arm motions, closure labels."""

    chunk: torch.Tensor  # (B, H, A) standardised
    arm_motion: torch.Tensor  # (B, H, 3) end-effector translation, m
    closed: torch.Tensor  # (B,) 0/1
    aux: torch.Tensor  # (B, X) standardised
    proposal: torch.Tensor | None = None  # (B, A) standardised next-step proposal, 0 where none
    has_proposal: torch.Tensor | None = None  # (B,) 0/1


def l1_term(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B,) mean absolute error over every dimension but the first."""
    return (prediction - target).abs().flatten(1).mean(dim=1)


def l2_term(prediction: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(B,) mean squared error over every dimension but the first."""
    return ((prediction - target) ** 2).flatten(1).mean(dim=1)


def direction_term(predicted_motion: torch.Tensor, motion: torch.Tensor) -> torch.Tensor:
    """(B,) mean over the chunk of 1 - cos(predicted, demonstrated) arm motion; chunk steps
    where the demonstration is still count 0."""
    moving = (motion.norm(dim=-1) > STILL_M).float()
    cos = F.cosine_similarity(predicted_motion, motion, dim=-1, eps=1e-8)
    return ((1.0 - cos) * moving).sum(dim=1) / moving.sum(dim=1).clamp(min=1.0)


def closure_term(logit: torch.Tensor, closed: torch.Tensor) -> torch.Tensor:
    """(B,) binary cross-entropy of the closure logit."""
    return F.binary_cross_entropy_with_logits(logit, closed, reduction="none")


def parts_term(output: MemberOutput, chunk: torch.Tensor) -> torch.Tensor:
    """(B,) L1 + L2 of the enhancement's arm and hand heads (0 without them)."""
    if output.arm_part is None or output.hand_part is None:
        return torch.zeros(chunk.shape[0], device=chunk.device)
    arm, hand = chunk[..., :MOTION_DIM], chunk[..., MOTION_DIM:]
    return (l1_term(output.arm_part, arm) + l2_term(output.arm_part, arm)
            + l1_term(output.hand_part, hand) + l2_term(output.hand_part, hand))


def dagger_term(output: MemberOutput, targets: Targets) -> torch.Tensor:
    """(B,) the hinge of the prediction's next-step L1 error over the proposal's (0 without)."""
    if targets.proposal is None or targets.has_proposal is None:
        return torch.zeros(output.chunk.shape[0], device=output.chunk.device)
    human = targets.chunk[:, 0]
    mine = (output.chunk[:, 0] - human).abs().mean(dim=-1)
    theirs = (targets.proposal - human).abs().mean(dim=-1)
    return torch.relu(mine - theirs) * targets.has_proposal


def per_sample_terms(output: MemberOutput, targets: Targets, predicted_motion: torch.Tensor,
                     config: LossConfig) -> dict[str, torch.Tensor]:
    """Each active term's (B,) values; `predicted_motion` is the prediction's end-effector
    translation in m (the direction is a physical one, not a standardised one)."""
    compute = {
        "l1": lambda: l1_term(output.chunk, targets.chunk),
        "l2": lambda: l2_term(output.chunk, targets.chunk),
        "direction": lambda: direction_term(predicted_motion, targets.arm_motion),
        "closure": lambda: closure_term(output.closure, targets.closed),
        "aux_pose": lambda: l2_term(output.aux, targets.aux),
        "parts": lambda: parts_term(output, targets.chunk),
        "dagger": lambda: dagger_term(output, targets),
    }
    return {term: compute[term]() for term in config.active()}


def weighted_total(terms: dict[str, torch.Tensor], config: LossConfig) -> torch.Tensor:
    """(B,) the weighted sum of the terms."""
    weights = asdict(config)
    total = torch.zeros_like(next(iter(terms.values())))
    for name, values in terms.items():
        total = total + weights[name] * values
    return total
