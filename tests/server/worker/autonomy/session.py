"""An autonomy session in-process (`SessionRuntime` with the real simulator and a real, tiny
task policy) and the helpers its tests share: tick it, read what it applied and recorded."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sapien

from protocol import Limits
from server.worker.autonomy.config import AutonomyConfig
from server.worker.build import build_runtime
from server.worker.events import ControlChanged
from server.worker.mailbox import MailboxBatch
from server.worker.messages import (
    Command,
    OperatorIntent,
    OperatorPresence,
    OperatorSample,
    WorkerConfig,
)
from server.worker.modes import AutonomyMode
from server.worker.runtime import SessionRuntime
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Collector, Operator

NEVER = 1e9
"""An uncertainty threshold the tiny policy never crosses (tests of the other detectors)."""


@dataclass
class AutonomySession:
    runtime: SessionRuntime
    outlet: Collector
    operator: Operator = field(default_factory=Operator)
    actions: list[np.ndarray] = field(default_factory=list)
    """The action each step applied, in order."""

    @property
    def mode(self) -> AutonomyMode:
        assert isinstance(self.runtime.mode, AutonomyMode)
        return self.runtime.mode

    @property
    def state(self) -> str:
        return self.runtime.control.state.value

    def tick(self, sample: OperatorSample | None = None,
             intents: list[OperatorIntent] | None = None,
             commands: list[Command] | None = None) -> None:
        before = self.runtime.metrics.steps
        self.runtime.tick(MailboxBatch(sample, intents=intents or [], commands=commands or []))
        if self.runtime.metrics.steps > before:
            self.actions.append(self.mode._in_force.copy())  # type: ignore[union-attr]

    def intent(self, kind: str, sample: OperatorSample | None = None) -> None:
        self.tick(sample, intents=[self.operator.intent(kind)])

    def controls(self) -> list[tuple[str, str, str]]:
        return [(c.previous_state.value, c.state.value, c.trigger)
                for c in self.outlet.controls()]

    def last_control(self) -> ControlChanged:
        return self.outlet.controls()[-1]

    def end(self) -> None:
        self.tick(commands=[Command("end", 99)])
        self.runtime.join_recordings()


def autonomy_session(workcell: Workcell, checkpoint: Path, tmp_path: Path | None = None,
                     seed: int = 3, **autonomy: Any) -> AutonomySession:
    """A started autonomy session on `seed`, an operator connected; `autonomy` overrides
    `AutonomyConfig` (the uncertainty threshold defaults to `NEVER`, and the grasp hand-over to
    off: the tiny test policy's closure head fires wherever its few demonstrations closed, so
    a test of take-overs or detectors would find the grasp policy driving; the hand-over's own
    tests run the shipped policy and ask for it)."""
    outlet = Collector()
    config = WorkerConfig(
        session_id="auto", task="pick_place", robot="xarm7_ability", mode="autonomy", seed=seed,
        limits=Limits(), episode_time_limit_s=120.0,
        recordings_dir=str(tmp_path) if tmp_path is not None else None, record_points=32,
        task_checkpoint=str(checkpoint),
        autonomy=AutonomyConfig(**{"uncertainty_threshold": NEVER, "grasp_handoff": False,
                                   **autonomy}))
    mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
    runtime = build_runtime(config, workcell, mapper, outlet)
    runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                              commands=[Command("start", 1)]))
    return AutonomySession(runtime, outlet)


STILL = [0.0, 0.0, 0.0]
"""A controller pose that does not move (device metres)."""


def correct_once(session: AutonomySession) -> None:
    """The policy drives 24 steps, the operator takes over for 9 and hands back, 4 more, and
    the session ends (its recording closed)."""
    for _ in range(24):
        session.tick()
    operator = session.operator
    session.intent("take_over", operator.controller(STILL, grip=0.0))
    for i in range(8):
        session.tick(operator.controller([0.0, 0.003 * i, 0.0], grip=1.0, trigger=0.3))
    session.intent("hand_back", operator.controller(STILL, grip=0.0))
    for _ in range(4):
        session.tick()
    session.end()


def record_corrected_episode(workcell: Workcell, checkpoint: Path, out: Path) -> Path:
    """The recording of one `correct_once` episode (pre-intervention window 0.5 s)."""
    from server.worker.events import RecordingClosed

    session = autonomy_session(workcell, checkpoint, out, pre_intervention_s=0.5)
    correct_once(session)
    closed = session.outlet.events(RecordingClosed)
    assert closed and closed[0].totals is not None
    return Path(closed[0].totals.path)


def index_corrected_episodes(database: Any, store: Any, workcell: Workcell, checkpoint: Path,
                             out: Path, count: int = 3) -> None:
    """`count` `record_corrected_episode`s, each put in the store and indexed as an autonomy
    session's episode (as a server's journal would have)."""
    from storage.db import create_episode, create_session
    from storage.reconcile import reconcile_episode
    from storage.recording.provenance import read_provenance

    for n in range(count):
        path = record_corrected_episode(workcell, checkpoint, out / f"rec{n}")
        with database.transaction() as tx:
            session = create_session(tx, task="pick_place", robot="xarm7_ability",
                                     mode="autonomy")
            episode = create_episode(tx, session.id, control_hz=20.0)
            key = f"recordings/{session.id}/{path.name}"
            store.put_file(key, path)
            reconcile_episode(tx, episode.id, read_provenance(path), recording_key=key)


def world_pose(workcell: Workcell, base_xyz: np.ndarray) -> sapien.Pose:
    """A point of the robot's base frame as a world pose (where the env places actors)."""
    base = workcell.base_pose_world
    return sapien.Pose(p=list(base[:3]), q=list(base[3:])) * sapien.Pose(
        p=[float(v) for v in base_xyz])


def teleport_target(session: AutonomySession, base_xyz: np.ndarray) -> None:
    """Put the task's target object at `base_xyz` (robot base frame), at rest."""
    cell = session.runtime.scene.workcell
    target = cell.env.target  # type: ignore[attr-defined]
    target.set_pose(world_pose(cell, base_xyz))
    target.set_linear_velocity(np.zeros(3))
    target.set_angular_velocity(np.zeros(3))


def max_change(a: np.ndarray, b: np.ndarray, n_arm: int) -> float:
    """The largest arm joint-target change between two actions."""
    return float(np.max(np.abs(np.asarray(a)[:n_arm] - np.asarray(b)[:n_arm])))
