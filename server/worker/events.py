"""A session's events, one frozen dataclass per kind, the same type on both sides of the pipe.

The worker sends them (`EpisodeStarted`, `ControlChanged`, `EpisodeEnded`, `RecordingClosed`);
the server tracks its episodes from their fields, forwards each to the operator as a wire
``event`` and indexes it (`server.sessions`). The server adds the operator seat's events of the
same session (`OperatorConnected`, `OperatorDisconnected`), which only the index sees.

``payload()`` is the event's ``data`` as the wire, the index's ``events.payload`` and the
recordings have always spelled it (docs/protocol.md "Events"): keys that appear only with the
assisted modes' policies are left out without them, as before, and so are ``arm_source`` and
``hand_source`` while one source drives the whole robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from protocol import ControlSource
from protocol.vocabulary import EpisodeOutcome, EventKind, part_source_fields
from server.arbiter import HAND_HELD_STATES, ControlState, Signal
from server.worker.rewind import RewindLink

Outcome = EpisodeOutcome
"""How an episode ended (`protocol.vocabulary.EpisodeOutcome`)."""
ResetOptions = dict[str, str | float | int]
"""An episode's env reset options: ``object_id``, ``object_split``, ``camera_jitter``."""
Payload = dict[str, object]


@dataclass(frozen=True)
class PolicyVersions:
    """Which policies decide in this session: every control event of an assisted mode and its
    episodes' start say so, so the index knows which model handed over."""

    policy_version: str
    switcher_version: str | None
    switch_threshold: float | None = None
    """The switcher's hand-over threshold (None: no switcher, and then not in the payload)."""

    def payload(self) -> Payload:
        data: Payload = {"policy_version": self.policy_version,
                         "switcher_version": self.switcher_version}
        if self.switch_threshold is not None:
            data["switch_threshold"] = self.switch_threshold
        return data


@dataclass(frozen=True)
class GraspHandOver:
    """What planning the grasp at a hand-over found (none: ``grasp`` and ``plan`` are None)."""

    plan_ms: float
    grasp: tuple[float, ...] | None = None
    """Palm xyz, palm wxyz, finger targets: the recorded ``policy_proposal``."""
    plan: dict[str, float | int] | None = None
    """The planner's own figures (samples drawn, rejected, IK-checked, distance)."""

    def payload(self) -> Payload:
        data: Payload = {"plan_ms": self.plan_ms}
        if self.grasp is not None:
            data.update(grasp=list(self.grasp), plan=self.plan)
        return data


@dataclass(frozen=True)
class PartSources:
    """Who produces the arm's and the hand's commands, beside the step's overall source (who
    holds the robot's authority; docs/architecture.md "Per-step provenance"). The copilot:
    ``PartSources(arm=HUMAN, hand=POLICY_HAND)`` under the overall ``human``."""

    arm: ControlSource
    hand: ControlSource

    @classmethod
    def whole(cls, source: ControlSource) -> PartSources:
        """One source for the whole robot (every mode but the copilot, every state)."""
        return cls(source, source)

    def payload(self, source: ControlSource) -> Payload:
        """The event keys: ``arm_source``/``hand_source`` where a part is not ``source``'s."""
        return dict(part_source_fields(source, self.arm, self.hand))


@dataclass(frozen=True)
class ControlStamp:
    """Who controls the robot at a moment, and since when in sim time."""

    source: ControlSource
    trigger: str
    sim_time: float
    parts: PartSources | None = None
    """Each part's source (None: both are ``source``)."""

    @property
    def part_sources(self) -> PartSources:
        return self.parts if self.parts is not None else PartSources.whole(self.source)

    def payload(self) -> Payload:
        return {"source": self.source.value, "trigger": self.trigger, "sim_time": self.sim_time,
                **self.part_sources.payload(self.source)}


# --------------------------------------------------------------------------- worker -> server


@dataclass(frozen=True)
class EpisodeStarted:
    kind: ClassVar[EventKind] = EventKind.EPISODE_START
    episode: int
    episode_id: str
    """The recording's id (`storage.recording.ids.episode_recording_id`)."""
    seed: int
    reset_options: ResetOptions
    task: str
    robot: str
    target_object: str
    recording: str | None
    """The recording's path (None: the session does not record, or the file could not open)."""
    control: ControlStamp
    policies: PolicyVersions | None
    wall_time: float
    step: int = 0
    rewound_from: RewindLink | None = None
    """A branch a rewind started: the episode it continues (ended ``rewound``) and its step."""

    def payload(self) -> Payload:
        return {"seed": self.seed, "reset_options": self.reset_options,
                "episode_id": self.episode_id, "task": self.task, "robot": self.robot,
                "target_object": self.target_object, "recording": self.recording,
                "control": self.control.payload(),
                **(self.policies.payload() if self.policies is not None else {}),
                **({"rewound_from": self.rewound_from.payload()}
                   if self.rewound_from is not None else {})}


@dataclass(frozen=True)
class EpisodeEnded:
    kind: ClassVar[EventKind] = EventKind.EPISODE_END
    episode: int
    step: int
    outcome: Outcome
    reason: str | None
    steps: int
    sim_time: float
    duration_s: float
    success: bool
    """What the task said at the end (an operator may mark an episode otherwise)."""
    wall_time: float

    def payload(self) -> Payload:
        return {"outcome": self.outcome, "reason": self.reason, "steps": self.steps,
                "sim_time": self.sim_time, "duration_s": self.duration_s,
                "success": self.success}


@dataclass(frozen=True)
class ControlChanged:
    """One arbiter transition, stamped with the episode step it applies from."""

    kind: ClassVar[EventKind] = EventKind.CONTROL
    episode: int | None
    step: int | None
    source: ControlSource
    trigger: str
    previous: ControlSource
    signal: Signal
    sim_time: float
    state: ControlState
    previous_state: ControlState
    policies: PolicyVersions | None
    """Set in the modes with policies; only then does the payload carry the arbiter's states
    (teleop never splits authority, so its source says it all)."""
    hand_over: GraspHandOver | None
    wall_time: float
    parts: PartSources | None = None
    """Who produces each part's command from this step on (None: both are ``source``)."""

    @property
    def hand_held(self) -> bool:
        return self.state in HAND_HELD_STATES

    @property
    def part_sources(self) -> PartSources:
        return self.parts if self.parts is not None else PartSources.whole(self.source)

    def payload(self) -> Payload:
        data: Payload = {"source": self.source.value, "trigger": self.trigger,
                         "previous": self.previous.value, "signal": self.signal.value,
                         "sim_time": self.sim_time, **self.part_sources.payload(self.source)}
        if self.policies is not None:
            data.update(state=self.state.value, previous_state=self.previous_state.value,
                        hand_held=self.hand_held, **self.policies.payload(),
                        **(self.hand_over.payload() if self.hand_over is not None else {}))
        return data


@dataclass(frozen=True)
class RecordingTotals:
    path: str
    steps_written: int
    steps_dropped: int
    bytes: int


@dataclass(frozen=True)
class RecordingClosed:
    """An episode's recording is finished (or failed to close: its ``.partial`` stays for
    recovery); sent from the thread that closed it, after the episode's end."""

    kind: ClassVar[EventKind] = EventKind.RECORDING_CLOSED
    episode: int
    totals: RecordingTotals | None
    error: str | None
    wall_time: float
    step: None = None

    def payload(self) -> Payload:
        data: Payload = {"error": self.error}
        if self.totals is not None:
            data.update(path=self.totals.path, steps_written=self.totals.steps_written,
                        steps_dropped=self.totals.steps_dropped, bytes=self.totals.bytes)
        return data


WorkerEvent = EpisodeStarted | EpisodeEnded | ControlChanged | RecordingClosed
"""An event a worker sends about its session."""

# --------------------------------------------------------------------------- the server's own


@dataclass(frozen=True)
class OperatorConnected:
    kind: ClassVar[EventKind] = EventKind.OPERATOR_CONNECTED
    episode: int | None
    """The episode running when it happened, if one was."""
    connection: int
    resumed: bool
    wall_time: float
    step: None = None

    def payload(self) -> Payload:
        return {"connection": self.connection, "resumed": self.resumed}


@dataclass(frozen=True)
class OperatorDisconnected:
    kind: ClassVar[EventKind] = EventKind.OPERATOR_DISCONNECTED
    episode: int | None
    connection: int
    wall_time: float
    step: None = None

    def payload(self) -> Payload:
        return {"connection": self.connection}


SessionEvent = WorkerEvent | OperatorConnected | OperatorDisconnected
"""Every event the index keeps of a session."""
