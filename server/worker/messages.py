"""What the server and a session worker say to each other over their pipes.

Operator messages are forwarded already decoded and validated (`protocol` models), stamped with
the server's receive time on `time.monotonic()` — CLOCK_MONOTONIC is one clock for every process
on the machine, so the worker can difference it against its own actuation time. The session's
events (episode start and end, control changes, closed recordings) are typed one per kind in
`server.worker.events`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal, Protocol

from protocol import Alignment, ControllerInput, DeviceInfo, HandInput, Intent, Rewind, State
from protocol.limits import Limits
from server.worker.autonomy.config import AutonomyConfig
from server.worker.events import ResetOptions, WorkerEvent

SAMPLE_SLOT = "operator-sample"
STATE_SLOT = "state"


@dataclass(frozen=True)
class WorkerConfig:
    """Everything a worker needs to build its session; picklable for the spawn start method."""

    session_id: str
    task: str
    robot: str
    mode: str
    seed: int
    limits: Limits
    episode_time_limit_s: float
    recordings_dir: str | None
    """None disables recording."""
    record_points: int = 512
    record_points_every: int = 1
    operator: str | None = None
    grasp_checkpoint: str | None = None
    """Assisted modes: the grasp policy file (None: the shipped one)."""
    switcher_checkpoint: str | None = None
    """Assisted modes: the switcher file (None: the shipped one)."""
    grasp_label: str | None = None
    """``kind@version`` of `grasp_checkpoint` that the steps record (None: see
    `server.worker.assist.loading`)."""
    switcher_label: str | None = None
    object_split: str | None = None
    """Object split of every episode's target unless a reset names one (None: the task's
    default, train)."""
    camera_jitter: float = 0.0
    """m: re-mount the depth camera near its spot at every episode, drawn from the episode's
    seed (0: it stays where it is mounted)."""
    switch_threshold: float | None = None
    """``assist-neural``: the switcher's hand-over threshold (None: the detector's, 0.9)."""
    hand_policy: str = "learned"
    """``copilot``: the hand policy, ``learned`` or ``force-controller``
    (`server.worker.copilot.loading`)."""
    hand_checkpoint: str | None = None
    """``copilot`` with the learned hand policy: its file (None: the shipped one)."""
    hand_label: str | None = None
    """``kind@version`` of `hand_checkpoint` that the steps record."""
    task_checkpoint: str | None = None
    """``autonomy``: the task policy's file (None: the shipped one of the session's task)."""
    task_label: str | None = None
    """``kind@version`` of `task_checkpoint` that the steps record."""
    autonomy: AutonomyConfig = field(default_factory=AutonomyConfig)
    """``autonomy``: its take-over detection (`server.worker.autonomy.config`)."""
    rewind_buffer_s: float = 30.0
    """How far back a rewind reaches: the recent states kept (`server.worker.rewind`); 0: off."""


# --------------------------------------------------------------------------- server -> worker


@dataclass(frozen=True)
class OperatorSample:
    """A pose-stream message. Latest wins: the server coalesces these, the worker keeps one."""

    message: ControllerInput | HandInput
    received_at: float  # server time.monotonic() at receive


@dataclass(frozen=True)
class OperatorIntent:
    """An intent, or a rewind request. Never coalesced, never dropped: each one is handled
    once, in order."""

    message: Intent | Rewind
    received_at: float


@dataclass(frozen=True)
class OperatorPresence:
    """The operator seat changed: someone connected (with or without a device description)."""

    connected: bool
    device: DeviceInfo | None = None
    connection_id: int = 0


CommandKind = Literal["start", "pause", "resume", "reset", "end", "abandon", "rewind"]
"""``abandon``: the operator did not come back within the grace period; end the episode."""


@dataclass(frozen=True)
class Command:
    """A lifecycle command from the REST API. Answered by exactly one `CommandResult`."""

    kind: CommandKind
    request_id: int
    seed: int | None = None
    options: ResetOptions | None = None
    """``reset``: the env reset options (``object_id``, ``object_split``); the REST API has
    checked them against the task's object set (`server.task_objects`)."""
    seconds: float | None = None
    """``rewind``: how far back."""
    episode: int | None = None
    """``rewind``: the episode the caller means (None: the running one); ``abandon``: the
    episode to end, ended only if it is still the running one."""


@dataclass(frozen=True)
class PolicyUpdate:
    """A newly promoted version of one of the session's policies (``kind``: ``task``): the
    worker loads it beside the loop and runs it from its next episode, never mid-episode."""

    kind: str
    checkpoint: str
    label: str


# --------------------------------------------------------------------------- worker -> server


@dataclass(frozen=True)
class WorkerReady:
    pid: int
    joint_names: list[str]
    control_hz: float
    alignments: dict[str, Alignment]
    """Tracking-frame -> robot-base alignment per device frame convention (``y_up``, ``z_up``)."""
    startup_s: float


@dataclass(frozen=True)
class StateUpdate:
    """One control step's state; ``state.seq`` and ``state.t`` are restamped per connection."""

    state: State


@dataclass(frozen=True)
class OperatorNotice:
    """A non-fatal error for the operator (e.g. an intent the current mode does not support)."""

    code: str
    message: str
    ref_seq: int | None = None


@dataclass(frozen=True)
class CommandResult:
    request_id: int
    ok: bool
    error: str | None = None
    episode: int | None = None
    invalid: str | None = None
    """The request field whose value was refused (a rewind out of range: 422), where it was
    not the session's state (409)."""


@dataclass(frozen=True)
class LoopReport:
    """Periodic loop health, for the session detail and the loop benchmark."""

    ticks: int
    steps: int
    overruns: int
    max_lateness_ms: float
    tick_ms_p50: float
    tick_ms_p99: float
    latency_ms_p50: float | None
    latency_ms_p99: float | None
    coalesced_samples: int
    switcher_ms_p50: float | None = None
    """Assisted modes: switcher inference per step (None without a switcher)."""
    switcher_ms_p99: float | None = None
    grasp_plan_ms_max: float | None = None
    """Assisted modes: the slowest grasp plan at a hand-over so far."""
    episode: int | None = None
    """The episode in progress (None between episodes), and the steps it has taken so far:
    what the session detail shows as the running episode's ``steps``."""
    episode_steps: int = 0


@dataclass(frozen=True)
class WorkerFatal:
    """Sent just before a worker exits because of an exception it could not handle."""

    message: str
    traceback: str


ServerMessage = OperatorSample | OperatorIntent | OperatorPresence | Command | PolicyUpdate
"""Everything the server sends a worker."""
WorkerMessage = (WorkerReady | StateUpdate | WorkerEvent | OperatorNotice | CommandResult
                 | LoopReport | WorkerFatal)
"""Everything a worker sends the server."""


class Outlet(Protocol):
    """Where the worker's messages go (the pipe to the server, or a list in tests)."""

    def send(self, message: WorkerMessage, coalesce: str | None = None) -> None: ...


__all__ = [
    "SAMPLE_SLOT",
    "STATE_SLOT",
    "Command",
    "CommandKind",
    "CommandResult",
    "LoopReport",
    "OperatorIntent",
    "OperatorNotice",
    "OperatorPresence",
    "OperatorSample",
    "Outlet",
    "ServerMessage",
    "StateUpdate",
    "WorkerConfig",
    "WorkerEvent",
    "WorkerFatal",
    "WorkerMessage",
    "WorkerReady",
]
