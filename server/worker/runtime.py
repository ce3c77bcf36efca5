"""One session's control loop: operator input -> arbiter -> control mode -> physics -> record.

`SessionRuntime` is the loop and nothing else: the tick, the clock, the outlet. It does no
process or pipe handling, so tests drive it in-process with a real `Workcell`, and it builds
nothing heavy (`server.worker.build.build_runtime` loads the policies and resets the first
scene). Per control step it

1. applies what arrived (operator presence, lifecycle commands, intents — each intent once);
2. judges the operator's input (fresh / stale / gone) into the arbiter (`SessionControl`);
3. asks the control mode (`server.worker.modes`) for the signals it raises and for the arm's
   and hand's targets (the human's mapped input, a policy's action, or a hold);
4. steps the scene, stamps input-to-actuation latency (`LoopMetrics`), hands the step to the
   recording (a non-blocking call; `EpisodeLifecycle`), decides whether the episode is over,
   and publishes the state.

Nothing in a step waits for the network, the disk or the database: the outlet and the recorder
queue and return.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from protocol import IntentKind, Rewind
from protocol.vocabulary import EpisodeOutcome, EventKind
from server.arbiter import Signal, Transition
from server.worker.clock import FixedRateClock
from server.worker.control import SessionControl
from server.worker.episode import task_outcome
from server.worker.events import (
    ControlChanged,
    ControlStamp,
    GraspHandOver,
    Outcome,
    ResetOptions,
)
from server.worker.lifecycle import EpisodeLifecycle
from server.worker.link import OperatorLink
from server.worker.mailbox import InputMailbox, MailboxBatch
from server.worker.messages import (
    STATE_SLOT,
    Command,
    CommandResult,
    LoopReport,
    OperatorIntent,
    OperatorNotice,
    OperatorSample,
    Outlet,
    StateUpdate,
    WorkerConfig,
)
from server.worker.metrics import LoopMetrics
from server.worker.modes import ControlMode, Proposal, StepInput
from server.worker.rewind import RewindRefused
from server.worker.scene import Scene
from server.worker.state import build_state
from server.worker.teleop import TeleopMapper
from sim.errors import NonFiniteStateError, SimError
from storage.recording.ids import episode_recording_id

log = logging.getLogger(__name__)

MODE_INTENTS = frozenset({IntentKind.REQUEST_GRASP, IntentKind.TAKE_OVER, IntentKind.HAND_BACK})
"""Intents whose meaning is the mode's (`ControlMode.intent_signal`)."""
_MARKS = {IntentKind.MARK_SUCCESS: (EpisodeOutcome.SUCCEEDED, "operator_mark"),
          IntentKind.MARK_FAILURE: (EpisodeOutcome.FAILED, "operator_mark")}


class SessionRuntime:
    def __init__(self, config: WorkerConfig, scene: Scene, mapper: TeleopMapper,
                 mode: ControlMode, lifecycle: EpisodeLifecycle, outlet: Outlet, *,
                 now: Callable[[], float] = time.monotonic) -> None:
        self.config = config
        self.scene = scene
        self.mapper = mapper
        self.mode = mode
        self.lifecycle = lifecycle
        self.outlet = outlet
        self._now = now
        self.control_hz = scene.control_hz
        self.clock = FixedRateClock(self.control_hz, now=now)
        self.metrics = LoopMetrics(now)
        self.link = OperatorLink(mapper, stale_s=config.limits.stale_input_ms / 1000.0)
        self.control = SessionControl(mode, self._announce)
        self.started = False
        self.paused = False
        self.finished = False

    # ------------------------------------------------------------------ the loop

    def run(self, mailbox: InputMailbox) -> None:
        """Tick at the control rate until an ``end`` command or the server goes away."""
        self.metrics.coalesced_samples = lambda: mailbox.replaced_samples
        self.clock.rebase()
        while not self.finished:
            batch = mailbox.take()
            if batch.server_gone:
                log.warning("server went away; ending session %s", self.config.session_id)
                self.end_session("server_gone", outcome=EpisodeOutcome.INTERRUPTED)
                break
            self.tick(batch)
            self.clock.wait_next()
        self.join_recordings()

    def tick(self, batch: MailboxBatch) -> None:
        started = self._now()
        for presence in batch.presence:
            if self.link.update(presence):
                self.metrics.forget_sample()
        for command in batch.commands:
            self._command(command)
        for intent in batch.intents:
            self._intent(intent)
        for update in batch.policies:  # loaded beside the loop, run from the next episode
            self.mode.offer_policy(update)
        if not self.finished:
            self._control_step(batch.sample)
            self.control.forget_input()
        self.metrics.tick_done(started)
        if self.metrics.report_due():
            self.outlet.send(self.report())
            self.metrics.reported()

    def report(self) -> LoopReport:
        return self.metrics.report(self.clock, self.mode.timings(), self.lifecycle.running)

    def end_session(self, reason: str, *, outcome: Outcome = EpisodeOutcome.ABORTED) -> None:
        self._end_episode(outcome, reason)
        self.finished = True

    def join_recordings(self, timeout: float = 30.0) -> None:
        self.lifecycle.join(timeout)

    # ------------------------------------------------------------------ inputs

    def _command(self, command: Command) -> None:
        ok, error = True, None
        if command.kind == "start":
            if not self.started:
                self.started = True
                self._begin_episode(reset=False, options=self.lifecycle.resets.options())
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
            if command.episode == self._episode_index():  # not one a reset began since
                self._end_episode(EpisodeOutcome.ABORTED, "operator_lost")
        elif command.kind == "end":
            self.end_session("session_end")
        elif command.kind == "rewind":
            try:
                self._rewind(command.seconds if command.seconds is not None else 0.0,
                             command.episode)
            except RewindRefused as exc:
                self.outlet.send(CommandResult(command.request_id, False, str(exc),
                                               self._episode_index(), invalid=exc.field))
                return
        else:
            ok, error = False, f"unknown command {command.kind!r}"
        self.outlet.send(CommandResult(command.request_id, ok, error, self._episode_index()))

    def _episode_index(self) -> int | None:
        episode = self.lifecycle.episode
        return episode.index if episode is not None else None

    def _intent(self, item: OperatorIntent) -> None:
        if isinstance(item.message, Rewind):
            self._rewind_request(item.message)
            return
        intent, seq = item.message.intent, item.message.seq
        running = self.lifecycle.running
        self.lifecycle.record_event(EventKind.INTENT, {"intent": intent.value, "seq": seq,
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
        elif intent in (*_MARKS, IntentKind.END_EPISODE):
            if running is None:
                self._notice("no_episode", f"{intent.value}: no episode is running", seq)
            elif intent in _MARKS:
                self._end_episode(*_MARKS[intent])
            else:
                ended = (EpisodeOutcome.SUCCEEDED if self.scene.obs.success
                         else EpisodeOutcome.ABORTED)
                self._end_episode(ended, "operator_end")
        elif intent in MODE_INTENTS:
            self._mode_intent(intent, seq)

    def _mode_intent(self, intent: IntentKind, seq: int) -> None:
        signal = self.mode.intent_signal(intent)
        if signal is None:
            self._notice("not_available", f"{intent.value} needs an assisted mode; this "
                         f"session's mode is {self.config.mode}", seq)
        elif self.lifecycle.running is None or self.paused:
            self._notice("no_episode", f"{intent.value}: no episode is running", seq)
        elif not self.control.accepts(signal):
            self._notice("not_now", f"{intent.value} means nothing while control is "
                         f"{self.control.state.value} ({self.control.trigger})", seq)
        else:
            self.control.raise_signal(signal)

    def _rewind_request(self, message: Rewind) -> None:
        try:
            self._rewind(message.seconds, message.episode)
        except RewindRefused as exc:
            self._notice("rewind_refused", str(exc), message.seq)

    def _notice(self, code: str, message: str, ref_seq: int | None = None) -> None:
        self.outlet.send(OperatorNotice(code, message, ref_seq))

    # ------------------------------------------------------------------ episodes

    def _next_episode(self, seed: int | None, options: ResetOptions | None = None) -> None:
        self._end_episode(EpisodeOutcome.ABORTED, "reset")
        self._begin_episode(reset=True, seed=seed, options=self.lifecycle.resets.options(options))

    def _begin_episode(self, *, reset: bool, options: ResetOptions,
                       seed: int | None = None) -> None:
        self.lifecycle.begin(reset=reset, seed=seed, options=options,
                             device=self.link.device_kind)
        self.control.restart()
        self.mode.begin_episode(self.lifecycle.camera)
        self.metrics.forget_sample()
        self.lifecycle.capture()
        self.outlet.send(self.lifecycle.started(
            ControlStamp(self.control.source, self.control.trigger, self.scene.obs.sim_time,
                         self.control.parts),
            self.mode.versions()))
        self.clock.rebase()  # a reset is not a control step: do not count it as an overrun
        self.metrics.skip_tick()

    def _rewind(self, seconds: float, episode_index: int | None) -> None:
        """Go `seconds` back in the running episode (or the last one, if it ended and nothing
        began since: a rewind to before the failure that ended it) and record again from there:
        the episode ends ``rewound`` (its recording gets a ``rewind`` event naming its
        successor), and a new one, linked to it, starts from the state its step then acted on,
        in the human's hands. `RewindRefused`, naming the reachable range, for any other
        moment."""
        episode = self.lifecycle.episode
        history = self.lifecycle.history
        if not self.started or episode is None:
            raise RewindRefused("no episode has started: a rewind reaches back in the running "
                                "episode only")
        if episode_index is not None and episode_index != episode.index:
            raise RewindRefused(
                f"episode {episode_index} is not the current episode ({episode.index}): a "
                f"rewind reaches back in the current episode only; "
                f"{history.describe(episode.index, episode.steps)}", field="episode")
        point = history.point(seconds, episode.index, episode.steps)
        successor = self.lifecycle.next_index
        self.lifecycle.record_event(EventKind.REWIND, {
            "step": point.step, "seconds": seconds, "to_episode": successor,
            "to_episode_id": episode_recording_id(self.config.session_id, successor)})
        self._end_episode(EpisodeOutcome.REWOUND, "rewind")
        self.lifecycle.branch(point, self.link.device_kind)
        self.control.restart()
        self.mode.begin_branch(self.lifecycle.camera, point.command)
        self.metrics.forget_sample()
        self.lifecycle.capture()
        self.outlet.send(self.lifecycle.started(
            ControlStamp(self.control.source, self.control.trigger, self.scene.obs.sim_time,
                         self.control.parts),
            self.mode.versions()))
        if self.control.accepts(Signal.REWOUND):  # autonomy: the correction is the human's
            self.control.raise_signal(Signal.REWOUND)
        self.clock.rebase()  # a restore is not a control step: do not count it as an overrun
        self.metrics.skip_tick()

    def _end_episode(self, outcome: Outcome, reason: str | None) -> None:
        """End the episode in progress, if one is; the robot holds until the next one."""
        if self.lifecycle.end(outcome, reason):
            self.control.raise_signal(Signal.EPISODE_OVER)

    def _announce(self, transition: Transition, hand_over: GraspHandOver | None) -> None:
        episode = self.lifecycle.episode
        event = ControlChanged(
            episode=episode.index if episode is not None else None,
            step=episode.steps if episode is not None else None, source=transition.target,
            trigger=transition.trigger, previous=transition.source, signal=transition.signal,
            sim_time=self.scene.obs.sim_time, state=transition.state,
            previous_state=transition.previous_state, policies=self.mode.versions(),
            hand_over=hand_over, wall_time=time.time(), parts=self.control.parts)
        self.lifecycle.record_event(EventKind.CONTROL, event.payload())
        if episode is not None:
            for kind, payload in self.mode.transition_events(transition, episode.steps):
                self.lifecycle.record_event(kind, payload)
        self.outlet.send(event)

    # ------------------------------------------------------------------ control step

    def _control_step(self, sample: OperatorSample | None) -> None:
        episode = self.lifecycle.running
        if not self.started or self.paused or episode is None:
            if self.paused and episode is not None:
                self.control.raise_signal(Signal.PAUSED)
            self._publish(None)
            return
        step = StepInput(sample, self.link.liveness(sample, self._now()))
        self.control.judge_input(step.liveness)
        self.mode.raise_signals(step, self.control)
        proposal = self._propose(step)
        before = self.scene.obs
        actuated_at = self._now()
        try:
            obs = self.scene.step(proposal.action)
        except NonFiniteStateError as exc:
            self._notice("sim_error", f"the simulation became unstable: {exc}")
            self._end_episode(EpisodeOutcome.FAILED, "non_finite_state")
            self._publish(None)
            return
        self.metrics.steps += 1
        self.mapper.observe(obs.arm_q)
        self.metrics.measure(self.link.connection_id, proposal.applied, actuated_at)
        self.lifecycle.record_step(
            before, proposal.action, source=self.control.source, trigger=self.control.trigger,
            parts=self.control.parts, applied=proposal.applied,
            annotation=self.mode.annotate(self.control), latency_ms=self.metrics.latency_ms)
        episode.steps += 1
        ended = (task_outcome(obs.success, obs.failure, obs.sim_time,
                              self.config.episode_time_limit_s)
                 or self.mode.episode_outcome())
        self._publish(proposal.applied)
        if ended is not None:
            self._end_episode(*ended)
        else:
            self.lifecycle.capture()  # of this observation, for the next step's record

    def _propose(self, step: StepInput) -> Proposal:
        try:
            return self.mode.propose(step, self.control)
        except SimError as exc:  # e.g. an IK solve failure: hold this step, tell the operator
            self.metrics.sim_errors += 1
            self._notice("teleop_error", f"input not applied: {exc}",
                         step.sample.message.seq if step.sample is not None else None)
            return self.mode.hold()

    def _publish(self, applied: OperatorSample | None) -> None:
        if not self.link.connected:
            return  # nobody to show it to; saves the CPU that concurrent sessions need
        episode = self.lifecycle.episode
        state = build_state(
            self.scene.obs, episode=episode.index if episode is not None else None,
            source=self.control.source, trigger=self.control.trigger,
            clutch=self.mapper.clutch_engaged, loop_overruns=self.clock.overruns,
            input_age_ms=self.metrics.input_age_ms, latency_ms=self.metrics.latency_ms,
            applied=applied, switch_prob=self.mode.switch_prob, hand=self.mode.hand_status)
        self.outlet.send(StateUpdate(state), coalesce=STATE_SLOT)
