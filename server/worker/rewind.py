"""Rewind: the recent environment states of the running episode, and which one a request means.

The worker keeps, for the episode in progress, the simulation state each of its last steps acted
on (the state its record holds as ``env_state``) with the joint targets in force at that moment,
in a ring buffer of `RewindBuffer.capacity` steps (``TANDEM_REWIND_BUFFER_S`` seconds at the
control rate). A rewind ``seconds`` back resolves to the step ``round(seconds * control_hz)``
steps before the next one; the loop (`server.worker.runtime`) ends the episode ``rewound`` and
starts a new branch from that step's state (`EpisodeLifecycle.branch`).

A request for a moment the buffer does not hold (before the episode's first step, older than
the buffer, in another episode, or with nothing recorded yet) is a `RewindRefused` naming the
range that can be reached, in seconds and steps.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from server.errors import ServerError


class RewindRefused(ServerError, ValueError):
    """A rewind to a moment that is not held (its message names the range that is); `field`:
    the request's field refused (``seconds``, or ``episode`` for another episode)."""

    def __init__(self, message: str, field: str = "seconds") -> None:
        super().__init__(message)
        self.field = field


@dataclass(frozen=True)
class RewindPoint:
    """The moment a rewind returns to: the state step `step` of the episode acted on."""

    step: int
    """The episode step whose state this is (its record's ``env_state``)."""
    sim_step: int
    """The workcell's step counter then (a branch's sim time continues from its rewind)."""
    sim_time: float
    state: dict[str, Any]
    """`Workcell.sim_state()` as read then (nested numpy arrays)."""
    command: np.ndarray
    """The joint targets in force then (what the step before it applied)."""


@dataclass(frozen=True)
class RewindLink:
    """Where a branch came from: the episode it continues and the step it restarts at."""

    episode: int
    episode_id: str
    step: int
    sim_time: float

    def payload(self) -> dict[str, object]:
        return {"episode": self.episode, "episode_id": self.episode_id, "step": self.step,
                "sim_time": self.sim_time}


class RewindBuffer:
    def __init__(self, capacity: int, control_hz: float) -> None:
        self.capacity = max(0, capacity)
        self.control_hz = control_hz
        self._points: deque[RewindPoint] = deque(maxlen=self.capacity or 1)

    @classmethod
    def of_seconds(cls, seconds: float, control_hz: float) -> RewindBuffer:
        return cls(int(math.floor(seconds * control_hz)) + 1, control_hz)

    def clear(self) -> None:
        """A new episode (or branch): nothing of the last one can be reached."""
        self._points.clear()

    def keep(self, point: RewindPoint) -> None:
        if self.capacity:
            self._points.append(point)

    def point(self, seconds: float, episode: int, current_step: int) -> RewindPoint:
        """The state `seconds` back from the next step of `episode` (at `current_step`);
        `RewindRefused` with the reachable range when it is not held."""
        steps_back = round(seconds * self.control_hz) if math.isfinite(seconds) else -1
        target = current_step - steps_back
        held = [p for p in self._points if p.step < current_step]
        if steps_back < 1 or not held or not held[0].step <= target <= held[-1].step:
            raise RewindRefused(f"cannot rewind episode {episode} {seconds:g} s back: "
                                f"{self.describe(episode, current_step)}")
        point = next((p for p in held if p.step == target), None)
        if point is None:  # a gap (not kept): refuse rather than restore a neighbour
            raise RewindRefused(f"cannot rewind episode {episode} to step {target}: its state "
                                f"was not kept; {self.describe(episode, current_step)}")
        return point

    def describe(self, episode: int, current_step: int) -> str:
        """The range a rewind of `episode` at `current_step` can reach, for people."""
        held = [p for p in self._points if p.step < current_step]
        if not held:
            return (f"nothing to rewind to yet (episode {episode} has taken no step since it "
                    "started)" if self.capacity else "rewinding is off (TANDEM_REWIND_BUFFER_S=0)")
        hz = self.control_hz
        shortest, longest = 1 / hz, (current_step - held[0].step) / hz
        return (f"the valid range is {shortest:g} to {longest:g} s back (steps {held[0].step} "
                f"to {held[-1].step} of episode {episode}, now at step {current_step}; the "
                f"buffer holds the last {(self.capacity - 1) / hz:g} s)")
