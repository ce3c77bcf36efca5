"""Tandem's closed vocabularies: one enum per concept, for the wire, the recordings and the index.

They live here because `protocol` is the package every other one may import (`.importlinter`):
the server, the worker, storage, the policies and the clients all spell a session status, a
control source or an event kind with these members, so a word cannot drift between a message,
an MCAP file and a database row. The index stores the values as strings under CHECK
constraints built from these enums (`storage.db.base.string_enum`): adding, removing or renaming
a member of a stored enum is a migration (`migrations/versions/`), and `tests/migrations` checks
that the constraints list exactly these values.

The words and what they mean are in docs/architecture.md ("Per-step provenance") and
docs/protocol.md ("Control semantics", "Events").
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from types import MappingProxyType

# --------------------------------------------------------------------------- sessions


class SessionStatus(StrEnum):
    """A collection session's lifecycle: ``starting → ready → running ⇄ paused → ended``, or
    ``failed``/``interrupted``. The REST API shows it; the index stores the same words.

    One enum for both, so a row reads as the API shows it: the index's row says ``starting``
    from the session's creation (it said ``created`` before migration 0004). The journal does
    not store ``ready``: readiness matters only to the process that spawned the worker, and a
    later server run marks whatever was left live ``interrupted``.
    """

    STARTING = "starting"  # worker process spawning, scene being built
    READY = "ready"  # worker up, waiting for start
    RUNNING = "running"
    PAUSED = "paused"
    ENDED = "ended"
    FAILED = "failed"  # the worker crashed or never came up; what was recorded is kept
    INTERRUPTED = "interrupted"  # the server died while it was live (marked at the next start)


#: A session that may still change: its worker is (or may be) running.
LIVE_SESSION_STATUSES: frozenset[SessionStatus] = frozenset(
    {SessionStatus.STARTING, SessionStatus.READY, SessionStatus.RUNNING, SessionStatus.PAUSED}
)
#: A session that will never change again.
FINAL_SESSION_STATUSES: frozenset[SessionStatus] = frozenset(
    {SessionStatus.ENDED, SessionStatus.FAILED, SessionStatus.INTERRUPTED}
)

# --------------------------------------------------------------------------- episodes


class EpisodeOutcome(StrEnum):
    """How an episode ended: the recording's outcome record, the ``episode_end`` event's
    ``outcome`` and, once it ended, the indexed episode's status.

    A concept of its own, not just a status: a file, an event or a result always has one of
    these and can never say ``running``, so typing it as `EpisodeOutcome` rules that out.
    """

    SUCCEEDED = "succeeded"
    FAILED = "failed"
    ABORTED = "aborted"  # ended by the operator or the server before success or failure
    INTERRUPTED = "interrupted"  # a crash cut it short; nobody decided how it ended
    # An operator rewound it: this branch was abandoned at the rewind, and the episode that
    # continues from its rewound-to step (``rewound_from`` names this one) is the attempt's
    # successor. Excluded from training reads by default (`storage.db.EpisodeFilter`).
    REWOUND = "rewound"


class EpisodeStatus(StrEnum):
    """An indexed episode: ``running``, or ended with the `EpisodeOutcome` of the same word.

    The members repeat the outcomes' values on purpose (a test holds them equal): an enum
    cannot extend another, and the index's column needs one type for both.
    """

    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    ABORTED = "aborted"
    INTERRUPTED = "interrupted"
    REWOUND = "rewound"

    @property
    def outcome(self) -> EpisodeOutcome | None:
        """The outcome this status records; None while the episode runs."""
        return None if self is EpisodeStatus.RUNNING else EpisodeOutcome(self.value)

    @classmethod
    def of(cls, outcome: EpisodeOutcome) -> EpisodeStatus:
        """The status of an episode that ended with ``outcome``."""
        return cls(outcome.value)


# --------------------------------------------------------------------------- provenance


class ControlSource(StrEnum):
    """Who produced the applied action (docs/architecture.md, "Per-step provenance"): a step's
    overall source (who holds the robot's authority), and each `BodyPart`'s source (who
    produced that part's command), in the same words.

    The order is part of the wire: the binary state layout sends a source as its position here
    (`protocol.codec`, docs/protocol.md "Binary encoding"). Append, never reorder.
    """

    HUMAN = "human"
    POLICY_GRASP = "policy:grasp"
    POLICY_TASK = "policy:task"
    HUMAN_CORRECTION = "human:correction"
    HOLD = "hold"
    POLICY_HAND = "policy:hand"  # the copilot's hand policy: it drives the hand, not the arm


POLICY_SOURCES: frozenset[ControlSource] = frozenset(
    source for source in ControlSource if source.startswith("policy:"))
"""The sources that are a policy (a segment they drive names the version that drove it)."""

HUMAN_SOURCES: frozenset[ControlSource] = frozenset(
    source for source in ControlSource if source.startswith("human"))
"""The sources that are the human (teleoperating, or correcting a policy)."""

AUTONOMY_MODE = "autonomy"
"""The session mode in which a task policy drives and a human corrects it."""
CORRECTION_SOURCES: frozenset[ControlSource] = frozenset(
    {ControlSource.HUMAN_CORRECTION, ControlSource.POLICY_GRASP})
"""What an ``autonomy`` step under a correction records: the correcting human, or the grasp
policy they handed the grasp to (a correction is the only way to it in that mode)."""


def is_correction_step(mode: str, source: str) -> bool:
    """Whether a step recorded under `source` in a `mode` episode is part of a correction."""
    if mode == AUTONOMY_MODE:
        return source in CORRECTION_SOURCES
    return source == ControlSource.HUMAN_CORRECTION


def is_handed_over_step(source: str, hand_source: str) -> bool:
    """Whether a step recorded under `source`, its hand under `hand_source`, is one of the task
    policy's own grasp hand-overs: its authority, the grasp policy grasping for it (both parts)
    or holding its grip while the task policy's arm carries."""
    return source == ControlSource.POLICY_TASK and hand_source == ControlSource.POLICY_GRASP


class BodyPart(StrEnum):
    """The parts of the robot whose commands may come from different sources on one step (the
    copilot: the human's arm, the hand policy's hand). A recorded step names each part's
    `ControlSource` beside its overall one; ``steps_by_part`` counts steps per part."""

    ARM = "arm"
    HAND = "hand"


def part_source_fields(source: ControlSource, arm: ControlSource, hand: ControlSource
                       ) -> dict[str, str]:
    """What a ``control`` event (on the wire, in the index, in a recording) says of the parts:
    ``arm_source`` and ``hand_source`` when either differs from the overall ``source``, nothing
    when one source drives the whole robot, which is what an event without them has always
    meant. One rule, so the three spell it alike."""
    if arm == source and hand == source:
        return {}
    return {"arm_source": ControlSource(arm).value, "hand_source": ControlSource(hand).value}


class HandPhase(StrEnum):
    """Where a hand policy's grasp is (`policies.hand`; the copilot's ``state.hand.phase``).

    The order is part of the wire: the binary state layout sends a phase as its position here
    (`protocol.codec`). Append, never reorder."""

    OPEN = "open"  # no grasp: holding the open posture
    CLOSING = "closing"  # triggered: closing onto the object
    HOLDING = "holding"  # fingers settled on the object: keeping the grip
    RELEASING = "releasing"  # released: opening back to the open posture


class TriggerKind(StrEnum):
    """What handed control to the current source: the part of a trigger before any ``:``.

    A trigger is ``manual | switcher | failure:<reason> | takeover:<button|motion>`` (see
    `Trigger`); ``episode_end`` is the hold between two episodes, which the wire shows but no
    recording or index holds, since no step runs under it.
    """

    MANUAL = "manual"  # someone decided: a request, a pause, fresh input after a hold
    SWITCHER = "switcher"  # the learned switcher handed the grasp to the policy
    FAILURE = "failure"  # failure:<reason>: the previous source could not go on
    TAKEOVER = "takeover"  # takeover:<how>: the human took the robot back from a policy
    EPISODE_END = "episode_end"  # between episodes (wire only)


class TakeoverMethod(StrEnum):
    """How the human took the robot back: ``takeover:button``, ``takeover:motion``, or
    ``takeover:rewind`` (an autonomy episode rewound to before a failure starts in the human's
    hands, to record the correction)."""

    BUTTON = "button"
    MOTION = "motion"
    REWIND = "rewind"


#: A failure reason: a short snake_case word (``object_dropped``, ``stale_input``).
FAILURE_REASON_PATTERN = r"[a-z0-9][a-z0-9_.-]{0,63}"
#: Every trigger a recorded step or an indexed control segment may carry.
TRIGGER_PATTERN: re.Pattern[str] = re.compile(
    f"{TriggerKind.MANUAL}|{TriggerKind.SWITCHER}"
    f"|{TriggerKind.FAILURE}:{FAILURE_REASON_PATTERN}"
    f"|{TriggerKind.TAKEOVER}:(?:{'|'.join(TakeoverMethod)})"
)


@dataclass(frozen=True)
class Trigger:
    """A trigger taken apart: its kind and, for ``failure``/``takeover``, what follows ``:``.

    ``str(trigger)`` is the wire and file form; `Trigger.parse` reads one back.
    """

    kind: TriggerKind
    detail: str | None = None
    """The failure reason, or the `TakeoverMethod`'s value."""

    def __post_init__(self) -> None:
        text = str(self)
        if self.kind is not TriggerKind.EPISODE_END and not TRIGGER_PATTERN.fullmatch(text):
            raise ValueError(f"not a trigger: {text!r}")
        if self.kind is TriggerKind.EPISODE_END and self.detail is not None:
            raise ValueError(f"not a trigger: {text!r}")

    def __str__(self) -> str:
        return self.kind.value if self.detail is None else f"{self.kind.value}:{self.detail}"

    @classmethod
    def parse(cls, text: str) -> Trigger:
        """The trigger ``text`` spells; `ValueError` for anything outside the vocabulary."""
        kind, _, detail = text.partition(":")
        try:
            return cls(TriggerKind(kind), detail if detail else None)
        except ValueError:
            raise ValueError(f"not a trigger: {text!r}") from None

    @classmethod
    def failure(cls, reason: str) -> Trigger:
        return cls(TriggerKind.FAILURE, reason)

    @classmethod
    def takeover(cls, method: TakeoverMethod) -> Trigger:
        return cls(TriggerKind.TAKEOVER, TakeoverMethod(method).value)

    @property
    def recorded(self) -> bool:
        """Whether a recorded step or an indexed segment may carry it (all but the hold
        between episodes)."""
        return self.kind is not TriggerKind.EPISODE_END


def is_recorded_trigger(text: object) -> bool:
    """Whether ``text`` is a trigger that a recording or the index may hold."""
    return isinstance(text, str) and TRIGGER_PATTERN.fullmatch(text) is not None


def trigger_kind(text: str) -> TriggerKind | None:
    """The kind of the trigger ``text``; None for a string outside the vocabulary (a reader
    of the wire may meet a newer server's word and should not fail on it)."""
    try:
        return Trigger.parse(text).kind
    except ValueError:
        return None


# --------------------------------------------------------------------------- events


class EventKind(StrEnum):
    """What Tandem says happened, under one name on the wire (``event.kind``), in the worker's
    events, in the recordings' event topic and in the index's ``events`` table.

    Event kinds are an open set (the index and the recordings take any `EVENT_KIND_PATTERN`);
    these are the ones Tandem writes. Where each appears: docs/protocol.md "Events".
    """

    EPISODE_START = "episode_start"
    EPISODE_END = "episode_end"
    CONTROL = "control"  # the arbiter moved control: source, trigger, previous, signal, ...
    RECORDING_CLOSED = "recording_closed"
    INTENT = "intent"  # recording: an operator intent as the worker received it
    # recording: autonomy's take-over, with its pre-intervention window [window_start_step, step)
    TAKEOVER = "takeover"
    # recording: the branch's end at a rewind (its successor, the step it continues from)
    REWIND = "rewind"
    OPERATOR_CONNECTED = "operator_connected"  # index
    OPERATOR_DISCONNECTED = "operator_disconnected"  # index
    FAILURE = "failure"  # index: its payload carries a "reason"
    DEVICE = "device"  # wire: the answer to a device message
    SESSION_END = "session_end"  # wire: sent before close 4011
    RECORDER_DROPPED_STEPS = "recorder.dropped_steps"  # recording: the recorder fell behind
    RECORDER_UNENCODABLE_STEP = "recorder.unencodable_step"  # recording: a step it could not write


#: What any event kind must look like, Tandem's or another: a short lower-case identifier.
EVENT_KIND_PATTERN: re.Pattern[str] = re.compile(r"[a-z][a-z0-9_.:-]{0,63}")

#: Names that files and rows written by earlier versions use for an `EventKind`: recordings
#: and the index called the ``control`` event ``control_change`` (migration 0004 renamed the
#: index's rows; recordings are never rewritten).
LEGACY_EVENT_KINDS: Mapping[str, EventKind] = MappingProxyType(
    {"control_change": EventKind.CONTROL}
)


def canonical_event_kind(kind: str) -> str:
    """``kind`` under its current name: a legacy name becomes its `EventKind`, a kind of the
    open set stays as it is."""
    return LEGACY_EVENT_KINDS.get(kind, kind)


def event_kind_spellings(kind: str) -> frozenset[str]:
    """Every name an event of ``kind`` (current or legacy name) may carry in stored data."""
    current = canonical_event_kind(kind)
    return frozenset({current, *(old for old, new in LEGACY_EVENT_KINDS.items() if new == current)})


# --------------------------------------------------------------------------- training


class TrainingRunStatus(StrEnum):
    """A training job in the index: queued, then running, then one of the final three."""

    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


class ReleaseAction(StrEnum):
    """What happened to a policy kind's promoted version (the index's ``policy_release_events``):
    the gate promoted a version or refused it (a regression, both sets of figures kept), a person
    pinned, unpinned or rolled back."""

    PROMOTED = "promoted"
    REFUSED = "refused"
    PINNED = "pinned"
    UNPINNED = "unpinned"
    ROLLED_BACK = "rolled_back"


class RetrainTrigger(StrEnum):
    """Why a retraining job was queued: K new corrective episodes, the cron expression, or a
    request over REST or the CLI."""

    CORRECTIVE_EPISODES = "corrective_episodes"
    CRON = "cron"
    REQUEST = "request"


# --------------------------------------------------------------------------- access


class Role(StrEnum):
    """What an API key may do (docs/security.md has the table of every route): ``operator``
    creates and drives the sessions it is the operator of and reads their episodes and its own
    calibration; ``trainer`` reads everything (sessions, episodes, calibrations) but drives
    nothing; ``admin`` does everything, keys included. The index stores the word
    (``api_keys.role``); the clients name a role when an admin creates a key."""

    OPERATOR = "operator"
    TRAINER = "trainer"
    ADMIN = "admin"


__all__ = [
    "EVENT_KIND_PATTERN",
    "FAILURE_REASON_PATTERN",
    "FINAL_SESSION_STATUSES",
    "HUMAN_SOURCES",
    "AUTONOMY_MODE",
    "CORRECTION_SOURCES",
    "is_correction_step",
    "LEGACY_EVENT_KINDS",
    "LIVE_SESSION_STATUSES",
    "POLICY_SOURCES",
    "TRIGGER_PATTERN",
    "BodyPart",
    "ControlSource",
    "EpisodeOutcome",
    "EpisodeStatus",
    "EventKind",
    "ReleaseAction",
    "RetrainTrigger",
    "Role",
    "SessionStatus",
    "TakeoverMethod",
    "TrainingRunStatus",
    "Trigger",
    "TriggerKind",
    "canonical_event_kind",
    "event_kind_spellings",
    "is_recorded_trigger",
    "part_source_fields",
    "trigger_kind",
]
