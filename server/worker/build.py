"""The explicit build step of a session's loop: everything heavy happens here, once.

`build_runtime` picks the mode's class (an unknown mode fails first), loads its policies
(`PolicyUnavailable` when a checkpoint is missing), resets the scene for the first episode and
wires the loop's parts together, so that the worker reports ready with nothing heavy left and
`SessionRuntime`'s constructor does no work of its own.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from server.worker.assist.controller import AssistController
from server.worker.episode import EpisodeResets
from server.worker.lifecycle import EpisodeLifecycle
from server.worker.messages import Outlet, WorkerConfig
from server.worker.modes import AssistedMode, ControlMode, mode_class
from server.worker.runtime import SessionRuntime
from server.worker.scene import DEFAULT_POLICY_POINTS, Scene
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell


def build_mode(config: WorkerConfig, mapper: TeleopMapper, scene: Scene, *,
               assist: AssistController | None = None) -> ControlMode:
    """The session's mode. `assist`: the assisted modes' policies, built by the caller (tests
    give a heuristic planner); None loads them from the config's checkpoints."""
    cls = mode_class(config.mode)
    if assist is not None and issubclass(cls, AssistedMode):
        return cls(mapper, scene, assist)
    return cls.create(config, mapper, scene)


def build_runtime(config: WorkerConfig, workcell: Workcell, mapper: TeleopMapper,
                  outlet: Outlet, *, now: Callable[[], float] = time.monotonic,
                  assist: AssistController | None = None) -> SessionRuntime:
    """A session's loop, ready to tick: its mode built, its first scene reset."""
    scene = Scene(workcell, policy_points=config.record_points or DEFAULT_POLICY_POINTS)
    mode = build_mode(config, mapper, scene, assist=assist)
    resets = EpisodeResets.of(config)
    scene.reset(resets.seed_for(0), resets.options())
    lifecycle = EpisodeLifecycle(config, scene, resets, outlet)
    return SessionRuntime(config, scene, mapper, mode, lifecycle, outlet, now=now)
