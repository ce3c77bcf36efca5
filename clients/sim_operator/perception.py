"""What the simulated operator sees: the server's state, late by a reaction delay.

A human watching the robot acts on what their eyes reported a moment ago. ``DelayedView`` keeps
the states the client received, stamped with their arrival time, and answers "what did the scene
look like ``delay`` seconds ago". Poses come from ``State`` only (robot base frame): the
operator never reads the simulator.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from protocol import Pose, State
from protocol.rotations import quaternion_to_matrix


@dataclass(frozen=True)
class SeenPose:
    position: np.ndarray
    rotation: np.ndarray

    @classmethod
    def from_wire(cls, pose: Pose) -> SeenPose:
        return cls(np.asarray(pose.p, dtype=np.float64), quaternion_to_matrix(pose.q))


@dataclass(frozen=True)
class SceneView:
    """One remembered state: the end effector and the objects, robot base frame."""

    received_at: float
    state: State

    @property
    def ee(self) -> SeenPose:
        return SeenPose.from_wire(self.state.ee_pose)

    def object(self, name: str) -> SeenPose:
        try:
            return SeenPose.from_wire(self.state.objects[name])
        except KeyError:
            raise SimOperatorError(
                f"the server shows no object {name!r}; it shows {sorted(self.state.objects)}"
            ) from None


class DelayedView:
    """A bounded history of states; ``seen(now)`` is the one from ``delay_s`` ago."""

    def __init__(self, delay_s: float, horizon_s: float = 3.0) -> None:
        if delay_s < 0 or horizon_s <= delay_s:
            raise SimOperatorError("need 0 <= delay < horizon")
        self.delay_s = delay_s
        self.horizon_s = horizon_s
        self._history: deque[SceneView] = deque()
        self._last: State | None = None
        self._episode: int | None = None

    def record(self, state: State | None, now: float) -> None:
        if state is None or state is self._last:
            return
        if self._episode is not None and state.episode != self._episode:
            return  # a state from before the reset: that scene is gone
        self._last = state
        self._history.append(SceneView(now, state))
        while len(self._history) > 1 and self._history[1].received_at < now - self.horizon_s:
            self._history.popleft()

    def seen(self, now: float) -> SceneView:
        """The newest state that arrived at least ``delay_s`` before ``now`` (else the oldest)."""
        if not self._history:
            raise SimOperatorError("no state seen yet")
        cutoff = now - self.delay_s
        chosen = self._history[0]
        for view in self._history:
            if view.received_at > cutoff:
                break
            chosen = view
        return chosen

    @property
    def episode(self) -> int | None:
        """The episode whose states are recorded (None: any)."""
        return self._episode

    def latest(self) -> SceneView:
        if not self._history:
            raise SimOperatorError("no state seen yet")
        return self._history[-1]

    def clear(self, episode: int | None = None) -> None:
        """Forget everything; afterwards record only states of ``episode`` (None: any)."""
        self._history.clear()
        self._last = None
        self._episode = episode
