"""One session as the server sees it: lifecycle, its worker, its operator seat and episodes."""

from __future__ import annotations

import asyncio
import hmac
import itertools
import logging
import secrets
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime

from protocol import (
    Alignment,
    CloseCode,
    ControllerInput,
    DeviceInfo,
    ErrorMessage,
    HandInput,
    Intent,
    Rewind,
)
from protocol.messages import State
from server.api.schemas import LIVE_STATUSES, SessionCreate, SessionStatus
from server.catalog import action_joint_names, control_hz
from server.errors import InvalidSessionState, ServerError, WorkerFailed, WorkerStartTimeout
from server.policies.resolver import SessionPolicies
from server.sessions.journal import Journal
from server.sessions.seat import OperatorSeat
from server.settings import TandemSettings
from server.worker.autonomy.config import autonomy_config
from server.worker.events import (
    ControlChanged,
    EpisodeEnded,
    EpisodeStarted,
    OperatorConnected,
    OperatorDisconnected,
    ResetOptions,
    WorkerEvent,
)
from server.worker.handle import WorkerHandle
from server.worker.messages import (
    SAMPLE_SLOT,
    Command,
    CommandKind,
    CommandResult,
    LoopReport,
    OperatorIntent,
    OperatorNotice,
    OperatorPresence,
    OperatorSample,
    StateUpdate,
    WorkerConfig,
    WorkerFatal,
    WorkerReady,
)
from server.worker.rewind import RewindLink, RewindRefused

log = logging.getLogger(__name__)


@dataclass
class EpisodeInfo:
    index: int
    seed: int
    status: str = "running"
    reason: str | None = None
    steps: int = 0
    started_at: datetime = datetime.min
    ended_at: datetime | None = None
    sim_time: float | None = None
    reset_options: ResetOptions = field(default_factory=dict)  # e.g. the chosen object
    rewound_from: RewindLink | None = None
    """A branch a rewind started: the episode it continues, and the step it restarts at."""


def new_operator_token() -> str:
    """A fresh operator token: 192 random bits as hex. Hex, not URL-safe base64: operators paste
    the token into ``--token`` on a command line, and a base64 token starting with "-" (1 in 64)
    is taken by argparse for an option, so the command fails with a usage error."""
    return secrets.token_hex(24)


def _now() -> datetime:
    return datetime.now(UTC)


class LiveSession:
    def __init__(self, session_id: str, request: SessionCreate, settings: TandemSettings,
                 journal: Journal, policies: SessionPolicies | None = None) -> None:
        self.id = session_id
        # Resolved once, at creation: a policy registered later is for later sessions.
        self.policies = policies or SessionPolicies()
        self.task, self.robot, self.mode = request.task, request.robot, request.mode
        self.operator, self.seed = request.operator, request.seed
        self.object_split = request.object_split
        self.camera_jitter = request.camera_jitter
        self.autonomy = request.autonomy
        self.hand_policy = request.session_hand_policy
        self.settings, self.journal = settings, journal
        self.status = SessionStatus.STARTING
        self.failure: str | None = None
        self.created_at = _now()
        self.ended_at: datetime | None = None
        self._token = new_operator_token()
        self.control_hz = control_hz(self.robot)
        self.joint_names = action_joint_names(self.robot)
        self.alignments: dict[str, Alignment] = {}
        self.episodes: list[EpisodeInfo] = []
        self.loop_report: LoopReport | None = None
        self.latest_state: State | None = None  # what the dashboard's live view shows
        self.latest_control: tuple[str, str] | None = None  # (source, trigger)
        self.startup_s: float | None = None
        self.seat = OperatorSeat(settings.limits.resume_grace_s, self._operator_lost)
        self._left_episode: int | None = None  # the episode the last operator to leave left
        self.ready = asyncio.Event()
        self.lock = asyncio.Lock()  # serialises lifecycle commands
        self._request_ids = itertools.count(1)
        self._pending: dict[int, asyncio.Future[CommandResult]] = {}
        self._fatal: WorkerFatal | None = None
        self._stalled: str | None = None
        self.last_heard = time.monotonic()
        self.worker = WorkerHandle(self._worker_config(), self._on_worker_message,
                                   self._on_worker_exit, settings.worker_start_method)

    # ------------------------------------------------------------------ identity and auth

    @property
    def operator_token(self) -> str:
        return self._token

    def token_valid(self, token: str | None) -> bool:
        return token is not None and hmac.compare_digest(token.encode(), self._token.encode())

    @property
    def live(self) -> bool:
        return self.status in LIVE_STATUSES

    @property
    def current_episode(self) -> EpisodeInfo | None:
        return self.episodes[-1] if self.episodes else None

    def _worker_config(self) -> WorkerConfig:
        record = self.settings.record
        grasp, switcher, hand = self.policies.grasp, self.policies.switcher, self.policies.hand
        task = self.policies.task
        return WorkerConfig(
            session_id=self.id, task=self.task, robot=self.robot, mode=self.mode, seed=self.seed,
            limits=self.settings.protocol_limits,
            episode_time_limit_s=self.settings.episode_time_limit_s,
            recordings_dir=str(self.settings.recordings_dir / self.id) if record else None,
            record_points=self.settings.record_points,
            record_points_every=self.settings.record_points_every,
            operator=self.operator,
            grasp_checkpoint=str(grasp.path) if grasp is not None else None,
            switcher_checkpoint=str(switcher.path) if switcher is not None else None,
            grasp_label=grasp.label if grasp is not None else None,
            switcher_label=switcher.label if switcher is not None else None,
            object_split=self.object_split, camera_jitter=self.camera_jitter,
            switch_threshold=self.settings.switch_threshold, hand_policy=self.hand_policy,
            hand_checkpoint=str(hand.path) if hand is not None else None,
            hand_label=hand.label if hand is not None else None,
            task_checkpoint=str(task.path) if task is not None else None,
            task_label=task.label if task is not None else None,
            rewind_buffer_s=self.settings.rewind_buffer_s,
            autonomy=autonomy_config(self.autonomy),
        )

    # ------------------------------------------------------------------ lifecycle

    def spawn(self) -> None:
        self.worker.start()
        self.journal.session_created(self)

    async def wait_ready(self) -> None:
        if self.status == SessionStatus.FAILED:
            raise WorkerFailed(f"session {self.id} failed: {self.failure}")
        try:
            await asyncio.wait_for(self.ready.wait(), self.settings.worker_start_timeout_s)
        except TimeoutError:
            self._fail(f"worker did not become ready within "
                       f"{self.settings.worker_start_timeout_s:.0f} s")
            self.worker.kill()
            raise WorkerStartTimeout(self.failure) from None
        if self.status == SessionStatus.FAILED:
            raise WorkerFailed(f"session {self.id} failed: {self.failure}")

    async def command(self, kind: CommandKind, *, seed: int | None = None,
                      options: ResetOptions | None = None, seconds: float | None = None,
                      episode: int | None = None, timeout: float = 30.0) -> CommandResult:
        """`seconds`, `episode`: a rewind's (`RewindRefused` when the worker does not hold
        that moment)."""
        request_id = next(self._request_ids)
        future: asyncio.Future[CommandResult] = asyncio.get_running_loop().create_future()
        self._pending[request_id] = future
        if not self.worker.send(Command(kind, request_id, seed=seed, options=options,
                                        seconds=seconds, episode=episode)):
            self._pending.pop(request_id, None)
            raise WorkerFailed(f"session {self.id}: the worker is not running")
        try:
            result = await asyncio.wait_for(future, timeout)
        except TimeoutError:
            raise WorkerFailed(f"session {self.id}: worker did not answer {kind!r} "
                               f"within {timeout:.0f} s") from None
        finally:
            self._pending.pop(request_id, None)
        if not result.ok and result.invalid is not None:
            raise RewindRefused(result.error or f"{kind} refused", field=result.invalid)
        if not result.ok:
            raise InvalidSessionState(result.error or f"{kind} refused")
        return result

    def set_status(self, status: SessionStatus) -> None:
        if status != self.status:
            self.status = status
            if status in (SessionStatus.ENDED, SessionStatus.FAILED):
                self.ended_at = _now()
            self.journal.session_status(self)

    async def end(self) -> None:
        """Stop the worker (it closes its episode and recording) and close the operator."""
        if not self.live:
            return
        if self.worker.alive and self.ready.is_set():
            try:
                await self.command("end", timeout=self.settings.worker_stop_timeout_s)
            except ServerError as exc:  # a worker that cannot end cleanly is stopped anyway
                log.warning("session %s: clean end failed: %s", self.id, exc)
        elif self.worker.alive:
            self.worker.terminate()  # still building its scene: nothing recorded to close yet
        self.set_status(SessionStatus.ENDED)
        await self.worker.stop(self.settings.worker_stop_timeout_s)
        if self.seat.connection is not None:
            self.seat.connection.event("session_end", data={"status": self.status.value})
        self.seat.close_all(CloseCode.SESSION_ENDED, "session ended")

    def _fail(self, reason: str) -> None:
        if not self.live:
            return
        self.failure = reason
        episode = self.current_episode
        if episode is not None and episode.status == "running":
            episode.status, episode.reason, episode.ended_at = "interrupted", reason, _now()
            self.journal.episode_ended(self, episode)
        self.set_status(SessionStatus.FAILED)
        self.ready.set()  # wake anyone waiting for a start that will not come
        for future in self._pending.values():
            if not future.done():
                future.set_exception(WorkerFailed(f"session {self.id} failed: {reason}"))
        connection = self.seat.connection
        if connection is not None:
            connection.error("session_failed", f"the session worker failed: {reason}; "
                             "what was recorded is kept", fatal=True)
        self.seat.close_all(CloseCode.SESSION_FAILED, "session worker failed")
        self.journal.session_failed(self, reason)

    # ------------------------------------------------------------------ operator -> worker

    def operator_connected(self, connection_id: int, resumed: bool) -> None:
        self.worker.send(OperatorPresence(True, connection_id=connection_id))
        self.journal.event(self, OperatorConnected(self._running_index(), connection_id,
                                                   resumed, time.time()))

    def operator_disconnected(self, connection_id: int) -> None:
        self._left_episode = self._running_index()
        self.worker.send(OperatorPresence(False, connection_id=connection_id))
        self.journal.event(self, OperatorDisconnected(self._left_episode, connection_id,
                                                      time.time()))

    def _running_index(self) -> int | None:
        current = self.current_episode
        return current.index if current is not None and current.status == "running" else None

    def forward_device(self, message: DeviceInfo, connection_id: int) -> None:
        self.worker.send(OperatorPresence(True, device=message, connection_id=connection_id))

    def forward_sample(self, message: ControllerInput | HandInput, received_at: float
                       ) -> None:
        self.worker.send(OperatorSample(message, received_at), coalesce=SAMPLE_SLOT)

    def forward_intent(self, message: Intent | Rewind, received_at: float) -> None:
        self.worker.send(OperatorIntent(message, received_at))

    def _operator_lost(self) -> None:
        """The grace period ran out: the episode its operator left is abandoned (robot stays
        held). Only that one: a reset or rewind since then began another, which nobody left
        (an operator joining a session reset during the grace must not find it aborted)."""
        if (self._left_episode is not None and self.live and self.worker.alive
                and self.ready.is_set()):
            self.worker.send(Command("abandon", next(self._request_ids),
                                     episode=self._left_episode))

    # ------------------------------------------------------------------ worker -> server

    def check_stalled(self, now: float) -> bool:
        """Kill a ready worker that has gone silent; True if it did."""
        silent = now - self.last_heard
        if (self.live and self.ready.is_set() and self.worker.alive
                and silent > self.settings.worker_stall_timeout_s):
            self._stalled = f"stalled: no word from the worker for {silent:.0f} s"
            log.error("session %s: %s; killing it", self.id, self._stalled)
            self.worker.kill()
            return True
        return False

    def _on_worker_message(self, message: object) -> None:
        self.last_heard = time.monotonic()
        connection = self.seat.connection
        if isinstance(message, StateUpdate):
            self.latest_state = message.state
            if connection is not None:
                connection.send_state(message.state)
        elif isinstance(message, WorkerEvent):
            self._track_episode(message)
            self.journal.event(self, message)
            if connection is not None:
                connection.event(message.kind, step=message.step, episode=message.episode,
                                 data=message.payload())
        elif isinstance(message, OperatorNotice):
            if connection is not None:
                connection.send(ErrorMessage(seq=0, t=0.0, code=message.code,
                                             message=message.message, ref_seq=message.ref_seq))
        elif isinstance(message, CommandResult):
            future = self._pending.get(message.request_id)
            if future is not None and not future.done():
                future.set_result(message)
        elif isinstance(message, LoopReport):
            self.loop_report = message
            current = self.current_episode
            if (current is not None and current.status == "running"
                    and current.index == message.episode):
                current.steps = message.episode_steps  # the live count the detail shows
        elif isinstance(message, WorkerReady):
            self.alignments = message.alignments
            self.control_hz = message.control_hz
            self.startup_s = message.startup_s
            if self.status == SessionStatus.STARTING:
                self.set_status(SessionStatus.READY)
            self.ready.set()
        elif isinstance(message, WorkerFatal):
            self._fatal = message
            log.error("session %s worker failed: %s\n%s", self.id, message.message,
                      message.traceback)

    def _track_episode(self, event: WorkerEvent) -> None:
        if isinstance(event, ControlChanged):  # who holds the robot, operator or not
            self.latest_control = (event.source.value, event.trigger)
        elif isinstance(event, EpisodeStarted):
            self.latest_control = (event.control.source.value, event.control.trigger)
        if isinstance(event, EpisodeStarted):
            info = EpisodeInfo(event.episode, event.seed, started_at=_now(),
                               reset_options=dict(event.reset_options),
                               rewound_from=event.rewound_from)
            self.episodes.append(info)
            self.journal.episode_started(self, info)
        elif isinstance(event, EpisodeEnded):
            current = self.current_episode
            if current is not None and current.index == event.episode:
                current.status, current.reason = event.outcome, event.reason
                current.steps, current.sim_time = event.steps, event.sim_time
                current.ended_at = _now()
                self.journal.episode_ended(self, current)

    def _on_worker_exit(self, exit_code: int | None) -> None:
        if self.status == SessionStatus.ENDED:
            return
        reason = f"worker exited with code {exit_code}"
        if self._stalled is not None:
            reason += f" ({self._stalled})"
        elif self._fatal is not None:
            reason += f": {self._fatal.message}"
        log.error("session %s: %s", self.id, reason)
        self._fail(reason)
