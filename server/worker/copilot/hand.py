"""`CopilotHand`: the hand a copilot session's hand policy drives, one call per concern.

- `begin_episode(workcell)`: a new sensor (a reset rebuilds the articulation), the
  episode's open posture, the proximity trigger on the episode's object;
- `at_object(obs)`: the proximity rule (`server.worker.copilot.proximity`), every step;
- `grasp()` / `release()`: the arbiter's hand-over actions (close, open);
- `released(closure)`: the operator's release gesture while the policy grips;
- `step()`: the hand policy's command for the next control step, from the hand as it is now.

The open posture is the top cage grip's (`sim.scripted.grasps.ability_cage_preshape`: thumb
opposed like a post, fingers straight), the grip operators come down onto an object with when
they teleoperate. The object-specific preshape of the scripted grasps (fingers part-flexed, the
thumb flexed under the palm for a low object) strikes the object's top when the operator comes
down from above (docs/benchmarks-history.md, "Copilot vs teleop: what changed since the
scripted preshape").

A step whose sensing is unusable (non-finite or absurd contact forces: a simulator glitch)
holds the last command; `last.reason` says why, and the step's record carries it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from server.worker.assist.gestures import ReleaseDetector
from server.worker.copilot.loading import LoadedHandPolicy
from server.worker.copilot.proximity import HandProximity, ObjectSurface
from sim.hand_sensing import HandSensor
from sim.scripted.grasps import ability_cage_preshape

if TYPE_CHECKING:
    from policies.hand.interface import HandCommand, HandPhase
    from sim.workcell import Observation, Workcell


class CopilotHand:
    def __init__(self, loaded: LoadedHandPolicy, *, proximity: HandProximity | None = None,
                 release: ReleaseDetector | None = None) -> None:
        self.policy = loaded.policy
        self.version = loaded.version
        self.proximity = proximity or HandProximity()
        self.release_detector = release or ReleaseDetector()
        self._sensor: HandSensor | None = None
        self.open_posture: np.ndarray | None = None
        self.last: HandCommand | None = None
        """The command of the latest `step` (None before the episode's first)."""

    def begin_episode(self, workcell: Workcell) -> None:
        self._sensor = HandSensor(workcell.env, workcell.robot)
        self.open_posture = ability_cage_preshape()
        self.policy.reset(self.open_posture)
        self.proximity.begin(ObjectSurface.of(workcell.env.target_spec))
        self.release_detector.reset()
        self.last = None

    @property
    def phase(self) -> HandPhase:
        return self.policy.phase

    def at_object(self, obs: Observation) -> bool:
        """Whether the open hand has come to the object (see `HandProximity`)."""
        return self.proximity.update(obs.ee_pose, obs.objects[obs.target_object])

    def grasp(self) -> None:
        """Close on the object; this approach's proximity trigger and release gesture start
        over (a press before the grasp does not count as half a release)."""
        self.policy.grasp()
        self.proximity.disarm()
        self.release_detector.reset()

    def release(self) -> None:
        self.policy.release()

    def released(self, closure: float) -> bool:
        """Feed the operator's hand closure (0 open .. 1 closed); True on their release
        (closed, then opened: `ReleaseDetector`)."""
        return self.release_detector.update(closure)

    def step(self) -> HandCommand:
        """The policy's command for the next step (sensing the hand after the latest)."""
        if self._sensor is None:
            raise RuntimeError("begin_episode has not run")
        self.last = self.policy.step(self._sensor.read())
        return self.last

    @property
    def targets(self) -> np.ndarray:
        """The hand targets last commanded (the open posture before the first step)."""
        if self.last is not None:
            return self.last.targets.copy()
        if self.open_posture is None:
            raise RuntimeError("begin_episode has not run")
        return self.open_posture.copy()
