"""A session's episodes, one after another, and each one's recording.

`EpisodeLifecycle` numbers and seeds the episodes, resets the scene for each one, opens its
recording, writes its steps and events, and says when it started and ended (`EpisodeStarted`,
`EpisodeEnded`, then `RecordingClosed` from the thread that closes the file). What the control
side does at an episode's start and end (a fresh arbiter, the mode's reset, the hold between
episodes) is the loop's (`server.worker.runtime`).

Recording trouble never stops the robot: a recording that cannot be opened is reported to the
operator and the episode runs unrecorded.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np

from protocol import ControlSource
from protocol.vocabulary import EventKind
from server.worker.episode import Episode, EpisodeResets
from server.worker.events import (
    ControlStamp,
    EpisodeEnded,
    EpisodeStarted,
    Outcome,
    PartSources,
    PolicyVersions,
    RecordingClosed,
    RecordingTotals,
    ResetOptions,
)
from server.worker.messages import OperatorNotice, OperatorSample, Outlet, WorkerConfig
from server.worker.recording import (
    EpisodeRecording,
    StepAnnotation,
    episode_meta,
    flatten_env_state,
    step_record,
)
from server.worker.rewind import RewindBuffer, RewindLink, RewindPoint
from server.worker.scene import Capture, Scene
from sim.workcell import Observation
from storage.recording import RecordingSummary
from storage.recording.ids import episode_recording_id

log = logging.getLogger(__name__)


class EpisodeLifecycle:
    def __init__(self, config: WorkerConfig, scene: Scene, resets: EpisodeResets,
                 outlet: Outlet) -> None:
        self.config = config
        self.scene = scene
        self.resets = resets
        self.outlet = outlet
        self.episode: Episode | None = None
        """The current episode, or the last one once it ended (None before the first)."""
        self.recording: EpisodeRecording | None = None
        """The current episode's recording; None between episodes or when not recording."""
        self.reset_options: ResetOptions = {}
        self.camera: dict[str, list[float]] = {}
        """Where the depth camera is this episode (it moves at a reset with camera jitter)."""
        self._next_index = 0
        self._closers: list[threading.Thread] = []
        self.history = RewindBuffer.of_seconds(config.rewind_buffer_s, scene.control_hz)
        """The states of the episode's recent steps, for a rewind (`server.worker.rewind`)."""
        self._in_force: np.ndarray | None = None  # the joint targets the last step applied

    @property
    def running(self) -> Episode | None:
        """The episode in progress, if one is."""
        return self.episode if self.episode is not None and self.episode.active else None

    # ------------------------------------------------------------------ start and end

    def begin(self, *, reset: bool, seed: int | None, options: ResetOptions,
              device: str | None) -> Episode:
        """The next episode: its scene (reset unless the build step already did, for the
        first), its recording opened. `options`: the env reset options, which the recording
        keeps, since seed and options together reproduce the scene. Raises the task's
        `SimError` for a reset it refuses, before the episode takes an index."""
        index = self._next_index
        seed = self.resets.seed_for(index) if seed is None else seed
        if reset:
            self.scene.reset(seed, options)
        self._next_index += 1  # after the reset: a refused reset uses no episode index
        self.reset_options = dict(options)
        self.episode = Episode(index, seed)
        self.camera = self.scene.workcell.camera_in_base()
        self._fresh(None)
        self.recording = self._open_recording(self.episode, device)
        return self.episode

    @property
    def next_index(self) -> int:
        """The index the next episode (or branch) will take."""
        return self._next_index

    def branch(self, point: RewindPoint, device: str | None) -> Episode:
        """A new episode continuing the current one (which a rewind just ended) from `point`:
        the scene restored to the state that step acted on, the same seed and reset options,
        its recording linked to the branch it came from (``extra.rewound_from``)."""
        abandoned = self._current()
        self.scene.restore(point.state, point.sim_step)
        index = self._next_index
        self._next_index += 1
        link = RewindLink(abandoned.index, self._episode_id(abandoned.index), point.step,
                          point.sim_time)
        self.episode = Episode(index, abandoned.seed, rewound_from=link)
        self._fresh(point.command)
        self.recording = self._open_recording(self.episode, device)
        return self.episode

    def _fresh(self, command: np.ndarray | None) -> None:
        """A new episode or branch: none of the last one's states can be rewound to."""
        self.history.clear()
        obs = self.scene.obs
        self._in_force = (np.concatenate([obs.arm_q, obs.hand_q]) if command is None
                          else np.asarray(command, dtype=np.float64).copy())

    def started(self, control: ControlStamp, policies: PolicyVersions | None) -> EpisodeStarted:
        """The current episode's start, as the server hears of it."""
        episode = self._current()
        obs = self.scene.obs
        return EpisodeStarted(
            episode=episode.index, episode_id=self._episode_id(episode.index),
            seed=episode.seed, reset_options=self.reset_options, task=self.config.task,
            robot=self.config.robot, target_object=obs.target_object,
            recording=str(self.recording.path) if self.recording is not None else None,
            control=control, policies=policies, wall_time=time.time(), step=episode.steps,
            rewound_from=episode.rewound_from)

    def end(self, outcome: Outcome, reason: str | None) -> bool:
        """End the episode in progress (False if none is): report it, close its recording in
        the background with the scene's final state."""
        episode = self.running
        if episode is None:
            return False
        episode.finish(outcome, reason)
        obs = self.scene.obs
        self.outlet.send(EpisodeEnded(
            episode=episode.index, step=episode.steps, outcome=outcome, reason=reason,
            steps=episode.steps, sim_time=obs.sim_time,
            duration_s=time.time() - episode.started_wall, success=bool(obs.success),
            wall_time=time.time()))
        if self.recording is not None:
            recording, self.recording = self.recording, None
            final_state = flatten_env_state(self.scene.workcell.save_state()["sim"])
            index = episode.index
            self._closers.append(recording.close_in_background(
                outcome, reason, final_state,
                lambda summary, error: self._recording_closed(index, summary, error)))
        return True

    def join(self, timeout: float = 30.0) -> None:
        """Wait for the recordings being closed (the process must not exit under them)."""
        deadline = time.monotonic() + timeout
        for thread in self._closers:
            thread.join(max(0.0, deadline - time.monotonic()))
        self._closers.clear()

    # ------------------------------------------------------------------ what is recorded

    def capture(self) -> None:
        """Take what the next step's record needs of the current observation (its cloud every
        `record_points_every` steps, its env state). Done right after a step, after the state
        message: that keeps ~2 ms of work out of the next tick's input-to-actuation path."""
        episode = self._current()
        state = self.scene.workcell.sim_state() if self.history.capacity or self.recording \
            else None
        if state is not None and self.history.capacity and self._in_force is not None:
            obs = self.scene.obs
            self.history.keep(RewindPoint(episode.steps, obs.step, obs.sim_time, state,
                                          self._in_force))
        if self.recording is None or state is None:
            self.scene.captured = Capture()
            return
        config = self.config
        points = None
        if config.record_points and episode.steps % config.record_points_every == 0:
            points = self.scene.look(config.record_points)
        self.scene.captured = Capture(points, flatten_env_state(state))

    def record_step(self, before: Observation, action: np.ndarray, *, source: ControlSource,
                    trigger: str, applied: OperatorSample | None, annotation: StepAnnotation,
                    latency_ms: float | None, parts: PartSources | None = None) -> None:
        """Write the step just taken, which acted on `before` (a no-op when not recording);
        `parts`: who produced each part's command (None: `source` for both)."""
        self._in_force = np.asarray(action, dtype=np.float64).copy()
        if self.recording is None:
            return
        self.recording.write(step_record(
            episode_step=self._current().steps, before=before, action=action, source=source,
            trigger=trigger, applied=applied, annotation=annotation, latency_ms=latency_ms,
            captured=self.scene.captured, parts=parts))

    def record_event(self, kind: EventKind, payload: dict[str, object]) -> None:
        """An event in the recording at the current step (a no-op when not recording)."""
        if self.recording is not None:
            self.recording.event(kind, self._current().steps, payload)

    # ------------------------------------------------------------------ internals

    def _current(self) -> Episode:
        if self.episode is None:
            raise RuntimeError("no episode has begun")
        return self.episode

    def _episode_id(self, index: int) -> str:
        return episode_recording_id(self.config.session_id, index)

    def _open_recording(self, episode: Episode, device: str | None) -> EpisodeRecording | None:
        if self.config.recordings_dir is None:
            return None
        spec = self.scene.workcell.spec
        meta = episode_meta(self.config, episode, self.scene.obs,
                            reset_options=self.reset_options, device=device,
                            action_joint_names=list(spec.action_joint_names),
                            agent_uid=spec.agent_uid, control_hz=self.scene.control_hz,
                            camera=self.camera)
        try:
            return EpisodeRecording(Path(self.config.recordings_dir), meta)
        except Exception as exc:  # recording trouble must not stop the robot; say so
            log.exception("cannot open the recording of episode %s", meta.episode_id)
            self.outlet.send(OperatorNotice(
                "recording_failed", f"episode {episode.index} is not recorded: {exc}"))
            return None

    def _recording_closed(self, index: int, summary: RecordingSummary | None,
                          error: str | None) -> None:
        totals = None
        if summary is not None:
            totals = RecordingTotals(str(summary.path), summary.steps_written,
                                     summary.steps_dropped, summary.bytes_written)
        # Called on the closer thread: the outlet is thread-safe.
        self.outlet.send(RecordingClosed(episode=index, totals=totals, error=error,
                                         wall_time=time.time()))
