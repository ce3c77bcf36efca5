"""The workcell as a session sees it: the latest observation and the object's point cloud.

One `Scene` is shared by the loop (which steps it), the episode lifecycle (which resets it and
captures what the recording needs of each observation) and the control mode (whose policies
look at the object). The cloud the recording captured of the current observation is reused by
the policies, so a step renders the object's cloud once where it can.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from server.errors import ServerError
from server.worker.events import ResetOptions
from sim.pointcloud import PointCloudError
from sim.workcell import Observation, Workcell

DEFAULT_POLICY_POINTS = 512
"""Cloud size the policies see when the recording keeps none (`record_points` = 0)."""


class SceneNotReset(ServerError):
    """The scene was read before its first reset (the build step resets it)."""


@dataclass(frozen=True)
class Capture:
    """What the recording took of an observation, for the step that acts on it."""

    points: np.ndarray | None = None
    env_state: dict[str, np.ndarray] | None = None


class Scene:
    def __init__(self, workcell: Workcell, *, policy_points: int = DEFAULT_POLICY_POINTS) -> None:
        self.workcell = workcell
        self.control_hz = workcell.control_hz
        self._policy_points = policy_points
        self._obs: Observation | None = None
        self.captured = Capture()
        """Of the current observation (captured after the step that produced it)."""
        self._last_seen: np.ndarray | None = None
        # The cloud's sampling and depth noise, drawn from each episode's seed (`reset`), so
        # that an episode the policy drives replays exactly on its seed (the counterfactual
        # of a take-over, `tandem eval autonomy`).
        self._cloud_rng = np.random.default_rng()

    @property
    def obs(self) -> Observation:
        if self._obs is None:
            raise SceneNotReset("the scene has not been reset yet")
        return self._obs

    def reset(self, seed: int, options: ResetOptions) -> Observation:
        """A new episode's scene; raises the task's `SimError` for options it cannot take."""
        self._obs = self.workcell.reset(seed, options=options)
        self._cloud_rng = np.random.default_rng(seed)
        return self._obs

    def restore(self, sim_state: dict[str, Any], sim_step: int) -> Observation:
        """Back to a state read earlier this episode (a rewind): `Workcell.restore_sim_state`."""
        self._obs = self.workcell.restore_sim_state(sim_state, sim_step)
        return self._obs

    def step(self, action: np.ndarray) -> Observation:
        self._obs = self.workcell.step(action)
        return self._obs

    def look(self, n: int) -> np.ndarray | None:
        """The object's cloud as the camera sees it now, or None while it is fully hidden.

        An object inside a closed hand is often invisible from the camera: that is a normal
        state of the scene, not an error, and must never take the session down.
        """
        try:
            points = self.workcell.object_points(n, rng=self._cloud_rng)
        except PointCloudError:
            return None
        self._last_seen = points
        return points

    def policy_points(self) -> np.ndarray | None:
        """The cloud the policies decide on: the recording's of this observation if it took
        one, else a fresh look; while the object is hidden, the last cloud the camera had (as
        a tracker would); None if the camera has never seen it."""
        points = self.captured.points
        if points is None:
            points = self.look(self._policy_points)
        return points if points is not None else self._last_seen
