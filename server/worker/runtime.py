"""One session's control loop: operator input -> arbiter -> teleop mapping -> physics -> record.

`SessionRuntime` is the whole per-step logic of a worker and does no process or pipe handling,
so tests can drive it in-process with a real `Workcell`. Per control step it

1. applies what arrived (operator presence, lifecycle commands, intents — each intent once);
2. raises the liveness signal (fresh input / stale input / operator gone) into the arbiter;
3. maps the LATEST operator sample to joint targets when the human drives, else holds the last
   targets (the robot stands still; physics goes on);
4. steps the workcell, stamps input-to-actuation latency, hands the step to the recorder (a
   non-blocking call), decides whether the episode is over, and publishes the state.

Nothing in a step waits for the network, the disk or the database: the outlet and the recorder
queue and return.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from policies.switcher.features import camera_pose_of
from protocol import HandInput, IntentKind
from server.arbiter import (
    ASSISTED_MODES,
    HAND_HELD_STATES,
    ControlArbiter,
    ControlState,
    Signal,
    Transition,
)
from server.worker.assist.controller import AssistController
from server.worker.clock import FixedRateClock
from server.worker.episode import ABORTED, FAILED, INTERRUPTED, SUCCEEDED, Episode, task_outcome
from server.worker.mailbox import InputMailbox, MailboxBatch
from server.worker.messages import (
    STATE_SLOT,
    Command,
    CommandResult,
    LoopReport,
    OperatorIntent,
    OperatorNotice,
    OperatorPresence,
    OperatorSample,
    StateUpdate,
    WorkerConfig,
    WorkerEvent,
)
from server.worker.recording import EpisodeRecording, flatten_env_state
from server.worker.state import build_state
from server.worker.teleop import TeleopMapper
from sim.errors import NonFiniteStateError, SimError
from sim.pointcloud import PointCloudError
from sim.registry import env_id
from sim.workcell import Observation, Workcell
from storage.recording.ids import episode_recording_id

log = logging.getLogger(__name__)

REPORT_INTERVAL_S = 1.0
MIN_HAND_CONFIDENCE = 0.3
"""Hand samples tracked with less confidence hold the robot: a hand tracker that lost the hand
keeps extrapolating poses that nobody meant."""
_STATS_WINDOW = 4096
_ASSISTED_INTENTS = frozenset({IntentKind.REQUEST_GRASP, IntentKind.TAKE_OVER,
                               IntentKind.HAND_BACK})


class Outlet(Protocol):
    """Where the worker's messages go (the pipe to the server, or a list in tests)."""

    def send(self, message: Any, coalesce: str | None = None) -> None: ...


def _percentile(values: deque[float], q: float) -> float | None:
    return float(np.percentile(np.fromiter(values, float), q)) if values else None


class SessionRuntime:
    def __init__(
        self,
        config: WorkerConfig,
        workcell: Workcell,
        mapper: TeleopMapper,
        outlet: Outlet,
        *,
        now: Callable[[], float] = time.monotonic,
        assist: AssistController | None = None,
    ) -> None:
        """`assist`: the assisted modes' policies; None in an assisted mode loads them from
        the config's checkpoints (raising `PolicyUnavailable` when they are missing)."""
        self.config = config
        self.workcell = workcell
        self.mapper = mapper
        self.outlet = outlet
        self._now = now
        self.control_hz = workcell.control_hz
        self.stale_s = config.limits.stale_input_ms / 1000.0
        self.arbiter = ControlArbiter(config.mode, initial_trigger="failure:no_input")
        self.clock = FixedRateClock(self.control_hz, now=now)
        self.started = False
        self.paused = False
        self.finished = False
        self.episode: Episode | None = None
        self._next_index = 0
        self.connected = False
        self.connection_id = 0
        self.device_kind: str | None = None
        self._applied: OperatorSample | None = None  # the sample the last step applied
        self._applied_key: tuple[int, int] | None = None  # (connection, seq) already measured
        self._latency_ms: float | None = None
        self._input_age_ms: float | None = None
        self.recording: EpisodeRecording | None = None
        self._extras: tuple[np.ndarray | None, dict[str, np.ndarray] | None] = (None, None)
        self._last_visible_points: np.ndarray | None = None
        self._closers: list[Any] = []
        self.ticks = 0
        self._reset_this_tick = False
        self.steps = 0
        self.sim_errors = 0
        self._latencies: deque[float] = deque(maxlen=_STATS_WINDOW)
        self._tick_ms: deque[float] = deque(maxlen=_STATS_WINDOW)
        self._last_report = now()
        self._coalesced_samples: Callable[[], int] = lambda: 0
        if assist is None and config.mode in ASSISTED_MODES:
            from server.worker.assist.loading import load_assist_controller

            assist = load_assist_controller(config.mode, workcell.spec, config.grasp_checkpoint,
                                            config.switcher_checkpoint,
                                            grasp_label=config.grasp_label,
                                            switcher_label=config.switcher_label,
                                            switch_threshold=config.switch_threshold)
        self.assist = assist
        self._switch_prob: float | None = None
        self._reset_options: dict[str, Any] = {}  # of the current episode
        # The session's own reset options: its object split and its camera jitter.
        self._split_options: dict[str, Any] = (
            {"object_split": config.object_split} if config.object_split else {})
        self._camera_options: dict[str, Any] = (
            {"camera_jitter": config.camera_jitter} if config.camera_jitter else {})
        self.obs: Observation = workcell.reset(self._seed_for(0), options=self._episode_options())

    # ------------------------------------------------------------------ the loop

    def run(self, mailbox: InputMailbox) -> None:
        """Tick at the control rate until an ``end`` command or the server goes away."""
        self._coalesced_samples = lambda: mailbox.replaced_samples
        self.clock.rebase()
        while not self.finished:
            batch = mailbox.take()
            if batch.server_gone:
                log.warning("server went away; ending session %s", self.config.session_id)
                self.end_session("server_gone", outcome=INTERRUPTED)
                break
            self.tick(batch)
            self.clock.wait_next()
        self.join_recordings()

    def tick(self, batch: MailboxBatch) -> None:
        started = self._now()
        for presence in batch.presence:
            self._presence(presence)
        for command in batch.commands:
            self._command(command)
        for intent in batch.intents:
            self._intent(intent)
        if not self.finished:
            self._control_step(batch.sample)
        self.ticks += 1
        if not self._reset_this_tick:  # an env reset is not a control step (see rebase)
            self._tick_ms.append((self._now() - started) * 1000.0)
        self._reset_this_tick = False
        if self._now() - self._last_report >= REPORT_INTERVAL_S:
            self.outlet.send(self.report())
            self._last_report = self._now()

    # ------------------------------------------------------------------ inputs

    def _presence(self, presence: OperatorPresence) -> None:
        if presence.connected:
            if presence.connection_id != self.connection_id or not self.connected:
                self.mapper.forget_operator()  # a new connection starts with the clutch open
                self._applied, self._applied_key = None, None
            self.connection_id, self.connected = presence.connection_id, True
            if presence.device is not None:
                self.device_kind = presence.device.kind
                self.mapper.set_device_frame(presence.device.frame)
        elif presence.connection_id == self.connection_id:
            self.connected = False
            self.mapper.forget_operator()

    def _command(self, command: Command) -> None:
        ok, error = True, None
        if command.kind == "start":
            if not self.started:
                self.started = True
                self._begin_episode(reset=False, options=self._episode_options())
        elif command.kind == "pause":
            self.paused = True
        elif command.kind == "resume":
            self.paused = False
            self.clock.rebase()
        elif command.kind == "reset":
            if not self.started:
                ok, error = False, "the session has not started"
            else:
                try:
                    self._next_episode(command.seed, command.options)
                except SimError as exc:  # e.g. an object the task cannot take: refuse, live on
                    ok, error = False, f"reset refused: {exc}"
        elif command.kind == "abandon":
            if self.episode is not None and self.episode.active:
                self._end_episode(ABORTED, "operator_lost")
        elif command.kind == "end":
            self.end_session("session_end")
        else:
            ok, error = False, f"unknown command {command.kind!r}"
        episode = self.episode.index if self.episode is not None else None
        self.outlet.send(CommandResult(command.request_id, ok, error, episode))

    def _intent(self, item: OperatorIntent) -> None:
        intent, seq = item.message.intent, item.message.seq
        episode = self.episode
        if self.recording is not None and episode is not None and episode.active:
            self.recording.event("intent", episode.steps,
                                 {"intent": intent.value, "seq": seq,
                                  "source": item.message.source})
        if intent == IntentKind.CLUTCH_ENGAGE:
            self.mapper.set_clutch_latch(True)
        elif intent == IntentKind.CLUTCH_RELEASE:
            self.mapper.set_clutch_latch(False)
        elif intent == IntentKind.RESET:
            if self.started:
                self._next_episode(None)
            else:
                self._notice("not_started", "reset before the session started", seq)
        elif intent in (IntentKind.MARK_SUCCESS, IntentKind.MARK_FAILURE,
                        IntentKind.END_EPISODE):
            if episode is None or not episode.active:
                self._notice("no_episode", f"{intent.value}: no episode is running", seq)
            elif intent == IntentKind.MARK_SUCCESS:
                self._end_episode(SUCCEEDED, "operator_mark")
            elif intent == IntentKind.MARK_FAILURE:
                self._end_episode(FAILED, "operator_mark")
            else:
                self._end_episode(SUCCEEDED if self.obs.success else ABORTED, "operator_end")
        elif intent in _ASSISTED_INTENTS and self.assist is not None:
            self._assisted_intent(intent, seq)
        elif intent in _ASSISTED_INTENTS:
            self._notice("not_available", f"{intent.value} needs an assisted mode; this "
                         f"session's mode is {self.config.mode}", seq)

    def _assisted_intent(self, intent: IntentKind, seq: int) -> None:
        episode = self.episode
        if episode is None or not episode.active or self.paused:
            self._notice("no_episode", f"{intent.value}: no episode is running", seq)
            return
        signal = {IntentKind.REQUEST_GRASP: Signal.GRASP_REQUESTED,
                  IntentKind.TAKE_OVER: Signal.TAKE_OVER_BUTTON,
                  IntentKind.HAND_BACK: Signal.HAND_RELEASED}[intent]
        if not self.arbiter.accepts(signal):
            self._notice("not_now", f"{intent.value} means nothing while control is "
                         f"{self.arbiter.state.value} ({self.arbiter.trigger})", seq)
        elif signal == Signal.GRASP_REQUESTED:
            self._hand_over(signal)
        else:
            self._transition(self.arbiter.apply(signal))

    def _notice(self, code: str, message: str, ref_seq: int | None = None) -> None:
        self.outlet.send(OperatorNotice(code, message, ref_seq))

    # ------------------------------------------------------------------ episodes

    def _seed_for(self, index: int) -> int:
        return self.config.seed + index

    def _next_episode(self, seed: int | None, options: dict[str, Any] | None = None) -> None:
        if self.episode is not None and self.episode.active:
            self._end_episode(ABORTED, "reset")
        self._begin_episode(reset=True, seed=seed, options=self._episode_options(options))

    def _episode_options(self, chosen: dict[str, Any] | None = None) -> dict[str, Any]:
        """An episode's env reset options. A reset that names an object or split replaces the
        session's split, never mixes with it (a train object under the session's held-out split
        would be refused); the session's camera jitter applies whatever the reset chose."""
        return {**(chosen or self._split_options), **self._camera_options}

    def _begin_episode(self, *, reset: bool, seed: int | None = None,
                       options: dict[str, Any] | None = None) -> None:
        """`options`: the env reset options (object_id, object_split); the recording keeps
        them, since seed and options together are what reproduce the scene."""
        index = self._next_index
        seed = self._seed_for(index) if seed is None else seed
        if reset:
            self.obs = self.workcell.reset(seed, options=options)
        self._next_index += 1  # after the reset: a refused reset uses no episode index
        self._reset_options = dict(options or {})
        self.episode = Episode(index, seed)
        self.arbiter = ControlArbiter(self.config.mode, initial_trigger="failure:no_input")
        self.mapper.reset(self.obs.arm_q, self.obs.hand_q)
        camera = self.workcell.camera_in_base()  # re-mounted at a reset with camera_jitter
        if self.assist is not None:
            # A camera-frame switcher must see the cloud from where the camera is now.
            self.assist.reset(camera_pose=camera_pose_of(camera))
        self._switch_prob = None
        self._applied, self._applied_key = None, None
        self.recording = self._open_recording(self.episode, camera)
        self._extras = self._capture_extras(0)
        self._emit("episode_start", {
            "seed": seed, "reset_options": self._reset_options,
            "episode_id": self._episode_id(index), "task": self.config.task,
            "robot": self.config.robot, "target_object": self.obs.target_object,
            "recording": str(self.recording.path) if self.recording is not None else None,
            "control": {"source": self.arbiter.source.value, "trigger": self.arbiter.trigger,
                        "sim_time": self.obs.sim_time},
            **self._versions(),
        })
        self.clock.rebase()  # a reset is not a control step: do not count it as an overrun
        self._reset_this_tick = True

    def _end_episode(self, outcome: str, reason: str | None) -> None:
        episode = self.episode
        if episode is None or not episode.active:
            return
        episode.finish(outcome, reason)
        self._emit("episode_end", {
            "outcome": outcome, "reason": reason, "steps": episode.steps,
            "sim_time": self.obs.sim_time, "duration_s": time.time() - episode.started_wall,
            "success": bool(self.obs.success),
        })
        if self.recording is not None:
            recording, self.recording = self.recording, None
            final_state = flatten_env_state(self.workcell.save_state()["sim"])
            index = episode.index
            self._closers.append(recording.close_in_background(
                outcome, reason, final_state,
                lambda summary, error: self._recording_closed(index, summary, error)))
        self._transition(self.arbiter.apply(Signal.EPISODE_OVER), recorded=False)

    def end_session(self, reason: str, *, outcome: str = ABORTED) -> None:
        if self.episode is not None and self.episode.active:
            self._end_episode(outcome, reason)
        self.finished = True

    def _episode_id(self, index: int) -> str:
        return episode_recording_id(self.config.session_id, index)

    def _open_recording(self, episode: Episode, camera: dict[str, list[float]]
                        ) -> EpisodeRecording | None:
        if self.config.recordings_dir is None:
            return None
        from storage.recording import EpisodeMeta

        spec = self.workcell.spec
        meta = EpisodeMeta(
            episode_id=self._episode_id(episode.index), session_id=self.config.session_id,
            task=self.config.task, env_id=env_id(self.config.task), robot=self.config.robot,
            mode=self.config.mode, control_mode="pd_joint_pos", control_hz=self.control_hz,
            joint_names=list(self.obs.joint_names), seed=episode.seed,
            reset_options=dict(self._reset_options),
            env_kwargs={"robot_uids": spec.agent_uid, "object_split": "train"},
            operator_id=self.config.operator, device=self.device_kind,
            max_episode_steps=int(self.config.episode_time_limit_s * self.control_hz),
            extra={"action_joint_names": list(spec.action_joint_names),
                   "episode_index": episode.index, "target_object": self.obs.target_object,
                   "camera": camera},
        )
        try:
            return EpisodeRecording(Path(self.config.recordings_dir), meta)
        except Exception as exc:  # recording trouble must not stop the robot; say so
            log.exception("cannot open the recording of episode %s", meta.episode_id)
            self._notice("recording_failed", f"episode {episode.index} is not recorded: {exc}")
            return None

    def _recording_closed(self, index: int, summary: Any, error: str | None) -> None:
        data: dict[str, Any] = {"error": error}
        if summary is not None:
            data.update(path=str(summary.path), steps_written=summary.steps_written,
                        steps_dropped=summary.steps_dropped, bytes=summary.bytes_written)
        # Called on the closer thread: the outlet is thread-safe.
        self.outlet.send(WorkerEvent("recording_closed", None, index, data, time.time()))

    def join_recordings(self, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        for thread in self._closers:
            thread.join(max(0.0, deadline - time.monotonic()))
        self._closers.clear()

    # ------------------------------------------------------------------ control step

    def _liveness(self, sample: OperatorSample | None, now: float) -> Signal:
        if not self.connected:
            return Signal.OPERATOR_LEFT
        if sample is None:
            return Signal.NO_INPUT
        if now - sample.received_at > self.stale_s:
            return Signal.INPUT_STALE
        message = sample.message
        if isinstance(message, HandInput) and message.confidence < MIN_HAND_CONFIDENCE:
            return Signal.TRACKING_LOST
        return Signal.INPUT_FRESH

    def _versions(self) -> dict[str, Any]:
        if self.assist is None:
            return {}
        versions: dict[str, Any] = {"policy_version": self.assist.policy_version,
                                    "switcher_version": self.assist.switcher_version}
        if self.assist.detector is not None:
            versions["switch_threshold"] = self.assist.detector.threshold  # the rule that fires
        return versions

    def _transition(self, transition: Transition | None, *, recorded: bool = True,
                    extra: dict[str, Any] | None = None) -> None:
        if transition is None:
            return
        if not self.arbiter.human_drives:
            self.mapper.release()  # a hold opens the clutch: no jump when input comes back
        self._authority_changed(transition)
        data = {"source": transition.target.value, "trigger": transition.trigger,
                "previous": transition.source.value, "signal": transition.signal.value,
                "sim_time": self.obs.sim_time}
        if self.assist is not None:
            data.update(state=transition.state.value, previous_state=transition.previous_state.value,
                        hand_held=self.arbiter.hand_held, **self._versions(), **(extra or {}))
        step = self.episode.steps if self.episode is not None else None
        if recorded and self.recording is not None and step is not None:
            self.recording.event("control_change", step, data)
        self._emit("control", data)

    def _authority_changed(self, transition: Transition) -> None:
        """Hand the robot between controllers without a jump (see server.worker.assist)."""
        assist = self.assist
        if assist is None:
            return
        leaving_policy = (transition.previous_state == ControlState.POLICY_GRASP
                          and transition.state != ControlState.POLICY_GRASP)
        if leaving_policy:
            if assist.grasp is not None:
                # Continue from where the arm IS (the policy's command leads it while moving;
                # a take-over must stop the arm, not finish the stroke) with the policy's hand,
                # clutch open: the operator's next engage re-anchors at the robot's pose.
                self.mapper.adopt(np.concatenate([self.obs.arm_q, assist.grasp.hand_cmd]))
                if transition.state in HAND_HELD_STATES:
                    self.mapper.hold_hand(assist.grasp.hand_cmd)
            assist.end_grasp()
        if transition.state not in HAND_HELD_STATES and self.mapper.hand_held:
            self.mapper.hold_hand(None)
            if transition.signal == Signal.HAND_RELEASED and assist.detector is not None:
                assist.detector.reset()  # the object is let go: the next approach may switch

    def _visible_points(self, n: int) -> np.ndarray | None:
        """The object's cloud as the camera sees it now, or None while it is fully hidden.

        An object inside a closed hand is often invisible from the camera: that is a normal
        state of the scene, not an error, and must never take the session down.
        """
        try:
            points = self.workcell.object_points(n)
        except PointCloudError:
            return None
        self._last_visible_points = points
        return points

    def _assist_points(self) -> np.ndarray | None:
        points = self._extras[0]  # the cloud of the current observation, if recorded
        if points is None:
            points = self._visible_points(self.config.record_points or 512)
        # While hidden, policies see the last cloud the camera had, as a tracker would.
        return points if points is not None else self._last_visible_points

    def _hand_over(self, signal: Signal) -> None:
        assert self.assist is not None
        result = self.assist.hand_over(self._assist_points(), self.obs, 1.0 / self.control_hz)
        extra: dict[str, Any] = {"plan_ms": result.seconds * 1000.0}
        if result.plan is not None:
            extra.update(grasp=[float(v) for v in result.plan.as_vector()],
                         plan=result.plan.details)
        self._transition(self.arbiter.apply(signal), extra=extra)
        if result.failure is not None:
            self._transition(self.arbiter.apply(Signal.GRASP_FAILED, result.failure))

    def _assist_signals(self, sample: OperatorSample | None, fresh: bool) -> None:
        """The switcher (every step), and the operator gestures the current state listens to."""
        assist = self.assist
        assert assist is not None
        decision = assist.switch(self._assist_points(), self.obs,
                                 streaming=self.arbiter.state == ControlState.HUMAN)
        self._switch_prob = decision.probability if decision is not None else None
        if decision is not None and decision.fire and self.arbiter.accepts(Signal.SWITCH_FIRED):
            self._hand_over(Signal.SWITCH_FIRED)
        if not fresh or sample is None:
            return
        state = self.arbiter.state
        if state == ControlState.POLICY_GRASP and assist.takeover_detector.update(
                self.mapper.device_position(sample), self.mapper.clutch_wanted(sample)):
            self._transition(self.arbiter.apply(Signal.TAKE_OVER_MOTION))
        elif state == ControlState.GRASP_HELD and assist.release_detector.update(
                self.mapper.operator_closure(sample)):
            self._transition(self.arbiter.apply(Signal.HAND_RELEASED))

    def _policy_action(self, signal: Signal) -> np.ndarray | None:
        """The grasp policy's action this tick; None once it has handed control back."""
        assert self.assist is not None
        tick = self.assist.policy_step(self.obs)
        if not tick.done:
            return tick.action
        if tick.success:
            self._transition(self.arbiter.apply(Signal.GRASP_SUCCEEDED))
        else:
            self._transition(self.arbiter.apply(Signal.GRASP_FAILED, tick.reason))
        # The human's input was not judged while the policy drove: judge it now.
        self._transition(self.arbiter.apply(signal))
        return None

    def _control_step(self, sample: OperatorSample | None) -> None:
        episode = self.episode
        stepping = self.started and not self.paused and episode is not None and episode.active
        if not stepping:
            if self.paused and episode is not None and episode.active:
                self._transition(self.arbiter.apply(Signal.PAUSED))
            self._publish(None)
            return
        assert episode is not None
        now = self._now()
        signal = self._liveness(sample, now)
        self._transition(self.arbiter.apply(signal))
        policy_action = None
        if self.assist is not None:
            self._assist_signals(sample, signal == Signal.INPUT_FRESH)
            if self.arbiter.policy_drives:
                policy_action = self._policy_action(signal)
        applied = sample if self.arbiter.human_drives and policy_action is None else None
        try:
            if policy_action is not None:
                action = policy_action
            else:
                action = self.mapper.apply(applied) if applied is not None else self.mapper.hold()
        except SimError as exc:  # e.g. an IK solve failure: hold this step, tell the operator
            self.sim_errors += 1
            self._notice("teleop_error", f"input not applied: {exc}",
                         applied.message.seq if applied is not None else None)
            action, applied = self.mapper.hold(), None
        before = self.obs
        points, env_state = self._extras  # of `before`, captured after the previous step
        actuated_at = self._now()
        try:
            self.obs = self.workcell.step(action)
        except NonFiniteStateError as exc:
            self._notice("sim_error", f"the simulation became unstable: {exc}")
            self._end_episode(FAILED, "non_finite_state")
            self._publish(None)
            return
        self.steps += 1
        self.mapper.observe(self.obs.arm_q)
        self._measure(applied, actuated_at)
        self._record(episode, before, action, applied, points, env_state)
        episode.steps += 1
        ended = task_outcome(self.obs.success, self.obs.failure, self.obs.sim_time,
                             self.config.episode_time_limit_s)
        self._publish(applied)
        if ended is not None:
            self._end_episode(*ended)
        else:
            # The next step's record needs the point cloud and env state of the observation it
            # acts on, i.e. this one: capturing them now, after the physics and the state
            # message, keeps ~2 ms of work out of the next tick's input-to-actuation path.
            self._extras = self._capture_extras(episode.steps)

    def _capture_extras(self, step: int) -> tuple[np.ndarray | None, dict[str, np.ndarray] | None]:
        if self.recording is None:
            return None, None
        points = None
        if self.config.record_points and step % self.config.record_points_every == 0:
            points = self._visible_points(self.config.record_points)
        return points, flatten_env_state(self.workcell.sim_state())

    def _measure(self, applied: OperatorSample | None, actuated_at: float) -> None:
        self._latency_ms = None
        self._input_age_ms = None
        self._applied = applied
        if applied is None:
            return
        self._input_age_ms = (actuated_at - applied.received_at) * 1000.0
        key = (self.connection_id, applied.message.seq)
        if key != self._applied_key:  # first actuation of this sample: that is the latency
            self._applied_key = key
            self._latency_ms = self._input_age_ms
            self._latencies.append(self._latency_ms)

    def _record(self, episode: Episode, before: Observation, action: np.ndarray,
                applied: OperatorSample | None, points: np.ndarray | None,
                env_state: dict[str, np.ndarray] | None) -> None:
        if self.recording is None:
            return
        from storage.recording import StepRecord

        message = applied.message if applied is not None else None
        assist = self.assist
        proposal = None
        if assist is not None and assist.plan is not None and self.arbiter.policy_drives:
            proposal = assist.plan.as_vector()  # the grasp being executed (chosen at hand-over)
        self.recording.write(StepRecord(
            episode_step=episode.steps, sim_time=before.sim_time, wall_time_ns=time.time_ns(),
            control_source=self.arbiter.source.value, trigger=self.arbiter.trigger,
            operator_seq=message.seq if message is not None else None,
            operator_client_time=message.t if message is not None else None,
            operator_input=message.model_dump(mode="json") if message is not None else None,
            action=np.asarray(action, dtype=np.float64).copy(), policy_proposal=proposal,
            switch_prob=self._switch_prob,
            policy_version=assist.policy_version if assist is not None else None,
            switcher_version=assist.switcher_version if assist is not None else None,
            latency_ms=self._latency_ms, qpos=before.qpos, qvel=before.qvel,
            ee_pose=before.ee_pose, object_poses=before.objects, points=points,
            env_state=env_state,
        ))

    # ------------------------------------------------------------------ outputs

    def _emit(self, kind: str, data: dict[str, Any]) -> None:
        episode = self.episode
        self.outlet.send(WorkerEvent(
            kind, episode.steps if episode is not None else None,
            episode.index if episode is not None else None, data, time.time()))

    def _publish(self, applied: OperatorSample | None) -> None:
        if not self.connected:
            return  # nobody to show it to; saves the CPU that concurrent sessions need
        obs = self.obs
        episode = self.episode
        message = applied.message if applied is not None else None
        state = build_state(
            step=obs.step, episode=episode.index if episode is not None else None,
            sim_time=obs.sim_time, qpos=np.concatenate([obs.arm_q, obs.hand_q]),
            ee_pose=obs.ee_pose, objects=obs.objects, source=self.arbiter.source,
            trigger=self.arbiter.trigger, clutch=self.mapper.clutch_engaged,
            loop_overruns=self.clock.overruns, input_age_ms=self._input_age_ms,
            latency_ms=self._latency_ms,
            echo_seq=message.seq if message is not None else None,
            echo_t=message.t if message is not None else None,
        )
        if self._switch_prob is not None:
            state = state.model_copy(update={"switch_prob": self._switch_prob})
        self.outlet.send(StateUpdate(state), coalesce=STATE_SLOT)

    def report(self) -> LoopReport:
        assist, episode = self.assist, self.episode
        return LoopReport(
            ticks=self.ticks, steps=self.steps, overruns=self.clock.overruns,
            max_lateness_ms=self.clock.max_lateness_s * 1000.0,
            tick_ms_p50=_percentile(self._tick_ms, 50) or 0.0,
            tick_ms_p99=_percentile(self._tick_ms, 99) or 0.0,
            latency_ms_p50=_percentile(self._latencies, 50),
            latency_ms_p99=_percentile(self._latencies, 99),
            coalesced_samples=self._coalesced_samples(),
            switcher_ms_p50=_percentile(assist.switcher_ms, 50) if assist else None,
            switcher_ms_p99=_percentile(assist.switcher_ms, 99) if assist else None,
            grasp_plan_ms_max=max(assist.plan_ms) if assist and assist.plan_ms else None,
            episode=episode.index if episode is not None and episode.active else None,
            episode_steps=episode.steps if episode is not None and episode.active else 0,
        )
