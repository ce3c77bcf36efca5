"""The grasp's phases, shared by every hand policy: open, closing, holding, releasing.

A policy only decides the finger targets while it grips (closing and holding); this base class
owns the rest, so that the force controller and the learned policy behave the same around it:

- open: the open posture `reset` was given, until `grasp()`;
- closing: from the trigger until the closing joints have settled (slower than
  `settle_speed` for `settle_steps` steps in a row), or `max_closing_steps` have passed: an
  object that keeps a finger moving must not keep the phase at closing forever;
- holding: the policy keeps gripping (a force-adaptive grip keeps adapting);
- releasing: the open posture for `release_steps`, then open.

A step whose sensing is unusable (`HandSensing.valid` False: a glitch in the simulator) changes
nothing: the previous targets are held and the command says why. The policy is not stepped on
it, so a recurrent policy's state never sees the glitch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass

import numpy as np

from policies.errors import PolicyConfigError, PolicyInputError
from policies.hand.interface import HandCommand, HandPhase
from sim.hand_sensing import HandSensing
from sim.robots.fingertips import Fingertips, fingertips
from sim.robots.specs import RobotSpec, get_robot_spec


@dataclass(frozen=True)
class PhaseConfig:
    """When closing turns into holding, and how long releasing lasts (control steps, 20 Hz)."""

    settle_speed: float = 0.2  # rad/s
    settle_steps: int = 4
    max_closing_steps: int = 40  # 2 s
    release_steps: int = 10

    def __post_init__(self) -> None:
        if not (self.settle_speed > 0 and self.settle_steps >= 1 and self.max_closing_steps >= 1
                and self.release_steps >= 1):
            raise PolicyConfigError(f"phase settings out of range: {self}")


class PhasedHandPolicy(ABC):
    """A hand policy whose subclass supplies the grip (`_start_grip`, `_grip`)."""

    def __init__(self, robot: str, phases: PhaseConfig) -> None:
        self.spec: RobotSpec = get_robot_spec(robot)
        self.hand: Fingertips = fingertips(robot)  # a SimError for a hand without fingertips
        self.phases = phases
        self._lower = np.asarray(self.spec.hand_lower, dtype=np.float64)
        self._upper = np.asarray(self.spec.hand_upper, dtype=np.float64)
        self._closing = list(self.hand.closing_indices)
        self._open = np.asarray(self.spec.rest_hand_q, dtype=np.float64)
        self._last = self._open.copy()
        self._phase = HandPhase.OPEN
        self._steps_in_phase = 0
        self._settled_steps = 0
        self._gripping = False  # _start_grip has run for this grasp

    @property
    def phase(self) -> HandPhase:
        """The current phase."""
        return self._phase

    def reset(self, open_posture: np.ndarray) -> None:
        """Start an episode with the hand open at `open_posture`."""
        posture = np.asarray(open_posture, dtype=np.float64)
        if posture.shape != self._open.shape or not np.all(np.isfinite(posture)):
            raise PolicyInputError(f"open posture must be {self._open.shape[0]} finite joint "
                                   f"targets, got {posture!r}")
        self._open = np.clip(posture, self._lower, self._upper)
        self._last = self._open.copy()
        self._enter(HandPhase.OPEN)
        self._reset_policy()

    def grasp(self) -> None:
        """Close on the object (no effect while already closing or holding)."""
        if self._phase in (HandPhase.OPEN, HandPhase.RELEASING):
            self._enter(HandPhase.CLOSING)
            self._gripping = False

    def release(self) -> None:
        """Open the hand (no effect unless closing or holding)."""
        if self._phase in (HandPhase.CLOSING, HandPhase.HOLDING):
            self._enter(HandPhase.RELEASING)

    def step(self, sensing: HandSensing) -> HandCommand:
        """The hand targets for the next step."""
        if not sensing.valid:
            return HandCommand(self._last.copy(), self._phase,
                               reason=f"held the last command: {sensing.reason}")
        self._steps_in_phase += 1  # counting this one
        if self._phase is HandPhase.OPEN:
            targets = self._open
        elif self._phase is HandPhase.RELEASING:
            targets = self._open
            if self._steps_in_phase >= self.phases.release_steps:
                self._enter(HandPhase.OPEN)
        else:
            if not self._gripping:
                self._start_grip(sensing, self._last.copy())
                self._gripping = True
            targets = self._grip(sensing)
            self._track_settling(sensing)
        self._last = np.clip(np.asarray(targets, dtype=np.float64), self._lower, self._upper)
        return HandCommand(self._last.copy(), self._phase,
                           grip_force=float(sensing.tip_forces.sum()))

    def _track_settling(self, sensing: HandSensing) -> None:
        slow = np.all(np.abs(sensing.qd[self._closing]) < self.phases.settle_speed)
        self._settled_steps = self._settled_steps + 1 if slow else 0
        if self._phase is HandPhase.CLOSING and (
                self._settled_steps >= self.phases.settle_steps
                or self._steps_in_phase >= self.phases.max_closing_steps):
            self._enter(HandPhase.HOLDING)

    def _enter(self, phase: HandPhase) -> None:
        self._phase = phase
        self._steps_in_phase = 0
        self._settled_steps = 0

    def _reset_policy(self) -> None:  # noqa: B027 (optional hook: policies without state skip it)
        """Forget any per-episode state (a recurrent policy's memory)."""

    @abstractmethod
    def _start_grip(self, sensing: HandSensing, targets: np.ndarray) -> None:
        """The first gripping step of a grasp: the hand is at `sensing`, commanded `targets`."""

    @abstractmethod
    def _grip(self, sensing: HandSensing) -> np.ndarray:
        """(H,) targets while closing or holding."""
