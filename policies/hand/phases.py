"""The grasp's phases, shared by every hand policy: open, closing, holding, releasing.

A policy only decides the finger targets while it grips (closing and holding); this base class
owns the rest, so that the force controller and the learned policy behave the same around it:

- open: the open posture `reset` was given, until `grasp()`;
- closing: from the trigger until the grip is set, or `max_closing_steps` have passed (an
  object that keeps a finger moving must not keep the phase at closing forever). The grip is
  set when, over the last `settle_steps` steps, the thumb and at least one finger have touched
  the object (a fingertip force above `contact_force_n`) and stayed still (moved less than
  `settle_speed` on average), or when every closing joint has stayed still. Stillness is judged
  on the angles over the window, not on the velocity of a step: a fingertip pressed on an
  object chatters at +-1 rad/s while its angle stays within a hundredth of a radian, and the
  fingers that miss the object keep curling towards the palm; on the cage grip the old rule
  (every joint's velocity under `settle_speed`) never fired, so every grasp sat at closing for
  the full 2 s;
- holding: the policy keeps gripping (a force-adaptive grip keeps adapting);
- releasing: the open posture for `release_steps`, then open.

A step whose sensing is unusable (`HandSensing.valid` False: a glitch in the simulator) changes
nothing: the previous targets are held and the command says why. The policy is not stepped on
it, so a recurrent policy's state never sees the glitch.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import deque
from dataclasses import dataclass

import numpy as np

from policies.errors import PolicyConfigError, PolicyInputError
from policies.hand.interface import HandCommand, HandPhase
from sim.hand_sensing import HandSensing
from sim.robots.fingertips import Fingertips, fingertips
from sim.robots.specs import RobotSpec, get_robot_spec


@dataclass(frozen=True)
class PhaseConfig:
    """When closing turns into holding, and how long releasing lasts (control steps)."""

    settle_speed: float = 0.2  # rad/s, the mean over the window
    settle_steps: int = 4  # the window
    contact_force_n: float = 1.0  # a fingertip touches above this (its peak over the window)
    max_closing_steps: int = 40  # 2 s
    release_steps: int = 10
    control_dt: float = 0.05  # s per step (20 Hz)

    def __post_init__(self) -> None:
        if not (self.settle_speed > 0 and self.settle_steps >= 1 and self.max_closing_steps >= 1
                and self.release_steps >= 1 and self.contact_force_n > 0
                and self.control_dt > 0):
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
        self._window: deque[tuple[np.ndarray, np.ndarray]] = deque(
            maxlen=phases.settle_steps + 1)  # (closing angles, tip forces) of the latest steps
        self._gripping = False  # _start_grip has run for this grasp
        self._thumb = self.hand.fingers.index("thumb") if "thumb" in self.hand.fingers else None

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
        self._window.append((sensing.q[self._closing].copy(), sensing.tip_forces.copy()))
        if self._phase is HandPhase.CLOSING and (
                self._grip_set() or self._steps_in_phase >= self.phases.max_closing_steps):
            self._enter(HandPhase.HOLDING)

    def _grip_set(self) -> bool:
        """Whether the grip has set over the window (see the module docstring)."""
        if len(self._window) < (self._window.maxlen or 0):
            return False
        first, last = self._window[0][0], self._window[-1][0]
        phases = self.phases
        still = np.abs(last - first) < phases.settle_speed * phases.settle_steps * phases.control_dt
        if still.all():
            return True
        peak = np.max([forces for _, forces in self._window], axis=0)
        holding = still & (peak > phases.contact_force_n)  # per finger (closing joint)
        if self._thumb is None or not holding[self._thumb]:
            return False
        return int(holding.sum()) >= 2  # the thumb and a finger

    def _enter(self, phase: HandPhase) -> None:
        self._phase = phase
        self._steps_in_phase = 0
        self._window.clear()

    def _reset_policy(self) -> None:  # noqa: B027 (optional hook: policies without state skip it)
        """Forget any per-episode state (a recurrent policy's memory)."""

    @abstractmethod
    def _start_grip(self, sensing: HandSensing, targets: np.ndarray) -> None:
        """The first gripping step of a grasp: the hand is at `sensing`, commanded `targets`."""

    @abstractmethod
    def _grip(self, sensing: HandSensing) -> np.ndarray:
        """(H,) targets while closing or holding."""
