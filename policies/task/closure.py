"""How closed a hand command is: the label of the hand-closure loss term.

The VR-imitation seed trains a gripper open/close output with a sigmoid cross-entropy beside the
regression of the motion. A dexterous hand has no single open/close bit, so we derive one from
the commanded targets: the mean closing fraction of the fingers (0 at the open end of each
closing joint's range, 1 at the closed end), closed above `CLOSED_FRACTION`.

- Ability hand: the four fingers' ``_q1`` joints (the thumb's joints rotate and flex it into
  opposition in open preshapes too, so they say little about a grasp);
- parallel gripper (panda): the finger joint, closed towards its lower limit.
"""

from __future__ import annotations

import numpy as np

from policies.errors import PolicyInputError
from sim.robots.specs import RobotSpec

CLOSED_FRACTION = 0.3
"""Ability fingers: 0.63 rad of their 2.09 rad range; the scripted and operator preshapes are
<= 0.3 rad, the controller operator's grip 0.79 rad and the scripted and grasp-policy grips
1.2-1.6 rad, so the label does not sit on the fence."""


def closing_columns(spec: RobotSpec) -> tuple[np.ndarray, bool]:
    """Indices (into the hand part of the action) of the joints that close the hand, and
    whether closing moves them towards their lower limit."""
    if spec.gripper_kind == "parallel":
        return np.arange(len(spec.hand_joint_names)), True
    fingers = [i for i, name in enumerate(spec.hand_joint_names)
               if name.endswith("_q1") and not name.startswith("thumb")]
    if not fingers:
        raise PolicyInputError(f"{spec.name}: no finger joints to measure closure on")
    return np.asarray(fingers), False


def closure_fraction(spec: RobotSpec, hand_targets: np.ndarray) -> np.ndarray:
    """(...,) closing fraction in [0, 1] of (..., n_hand) hand targets."""
    hand = np.asarray(hand_targets, dtype=np.float64)
    if hand.shape[-1] != len(spec.hand_joint_names):
        raise PolicyInputError(f"{spec.name} has {len(spec.hand_joint_names)} hand joints, got "
                               f"targets of shape {hand.shape}")
    columns, towards_lower = closing_columns(spec)
    lower = np.asarray(spec.hand_lower)[columns]
    upper = np.asarray(spec.hand_upper)[columns]
    fraction = (hand[..., columns] - lower) / np.maximum(upper - lower, 1e-9)
    if towards_lower:
        fraction = 1.0 - fraction
    return np.clip(fraction, 0.0, 1.0).mean(axis=-1)


def is_closed(spec: RobotSpec, hand_targets: np.ndarray) -> np.ndarray:
    """(...,) bool: the command closes the hand."""
    return closure_fraction(spec, hand_targets) > CLOSED_FRACTION
