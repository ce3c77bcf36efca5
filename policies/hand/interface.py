"""What a hand policy is to its caller: a grasp trigger, a release, and one command per step.

The copilot mode drives the arm from the operator and the hand from a `HandPolicy`; the tactile
test and the data generator drive the arm from a script. Either way, per control step:

    policy.reset(open_posture)      # once per episode: the posture of the open hand
    policy.grasp()                  # the trigger (operator request, hand at the object)
    policy.release()                # the operator's release (open-hand gesture, trigger, hand_back)
    command = policy.step(sensing)  # after every step: `sim.hand_sensing.HandSensing`
    action[hand] = command.targets  # hand joint targets, `RobotSpec.hand_joint_names` order

`HandCommand.reason` is set when the policy could not use this step's sensing (a simulator
glitch) and held its previous command instead; the step record carries it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

# Where the hand is in a grasp: one vocabulary with the wire's state.hand.phase.
from protocol.vocabulary import HandPhase
from sim.hand_sensing import HandSensing


@dataclass(frozen=True)
class HandCommand:
    """One step's hand targets and what produced them."""

    targets: np.ndarray  # (H,) hand joint targets, action order
    phase: HandPhase
    reason: str | None = None  # set when this step held the last command, and why
    grip_force: float = 0.0  # N, sum of the fingertip forces the policy saw (0 if unusable)


class HandPolicy(Protocol):
    """A hand policy (the force controller, the learned policy)."""

    @property
    def name(self) -> str:
        """Short name for records and tables, e.g. ``force-controller`` or ``learned``."""
        ...

    @property
    def version(self) -> str:
        """What exactly runs: its config or its checkpoint version."""
        ...

    @property
    def phase(self) -> HandPhase:
        """The current phase."""
        ...

    def reset(self, open_posture: np.ndarray) -> None:
        """Start an episode with the hand open at `open_posture` (H,)."""
        ...

    def grasp(self) -> None:
        """Close on the object (no effect unless open or releasing)."""
        ...

    def release(self) -> None:
        """Open the hand (no effect unless closing or holding)."""
        ...

    def step(self, sensing: HandSensing) -> HandCommand:
        """The hand targets for the next control step, from the hand as it is now."""
        ...
