"""The closed vocabularies of the index: statuses, control sources, triggers.

Values are stored as strings (with CHECK constraints for the enums) so that the database reads
the same as the recordings and the wire protocol, where these words also appear.
"""

from __future__ import annotations

import re
from enum import StrEnum
from typing import TypeVar

from storage.errors import InvalidValueError


class SessionStatus(StrEnum):
    CREATED = "created"
    RUNNING = "running"
    PAUSED = "paused"
    ENDED = "ended"
    FAILED = "failed"  # the worker crashed; what was recorded is kept
    INTERRUPTED = "interrupted"  # the server died while the session was live


class EpisodeStatus(StrEnum):
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    ABORTED = "aborted"  # ended by the operator or the server before success or failure
    INTERRUPTED = "interrupted"  # a crash cut it short; its recording was recovered


FINISHED_EPISODE_STATUSES = frozenset(
    {EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED}
)


class ControlSource(StrEnum):
    """Who produced the applied action (see "Per-step provenance" in docs/architecture.md)."""

    HUMAN = "human"
    POLICY_GRASP = "policy:grasp"
    POLICY_TASK = "policy:task"
    HUMAN_CORRECTION = "human:correction"
    HOLD = "hold"


class TrainingRunStatus(StrEnum):
    QUEUED = "queued"
    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    CANCELLED = "cancelled"


FINISHED_TRAINING_STATUSES = frozenset(
    {TrainingRunStatus.SUCCEEDED, TrainingRunStatus.FAILED, TrainingRunStatus.CANCELLED}
)

# What handed control to the current source: manual | switcher | failure:<reason> |
# takeover:<button|motion>. The failure reason is a short snake_case word (object_dropped).
TRIGGER_PATTERN = re.compile(
    r"manual|switcher|failure:[a-z0-9][a-z0-9_.-]{0,63}|takeover:(button|motion)"
)

# Event kinds and policy kinds are open sets of short identifiers (control_change, takeover,
# failure, episode_start...; grasp, switcher, task:pick_place...).
IDENTIFIER_PATTERN = re.compile(r"[a-z][a-z0-9_.:-]{0,63}")


E = TypeVar("E", bound=StrEnum)


def parse_enum(enum_type: type[E], value: object, field: str) -> E:
    """``value`` as a member of ``enum_type``; anything else is an :class:`InvalidValueError`."""
    if isinstance(value, enum_type):
        return value
    try:
        return enum_type(value)
    except ValueError:
        allowed = ", ".join(member.value for member in enum_type)
        raise InvalidValueError(f"{field} must be one of {allowed}; got {value!r}") from None


def validate_trigger(trigger: str) -> str:
    """``trigger`` unchanged if it is in the trigger vocabulary, else :class:`InvalidValueError`."""
    if not isinstance(trigger, str) or not TRIGGER_PATTERN.fullmatch(trigger):
        raise InvalidValueError(
            "trigger must be manual, switcher, failure:<reason> or takeover:<button|motion>; "
            f"got {trigger!r}"
        )
    return trigger


def validate_identifier(value: str, field: str) -> str:
    """``value`` unchanged if it is a short lower-case identifier (event kind, policy kind)."""
    if not isinstance(value, str) or not IDENTIFIER_PATTERN.fullmatch(value):
        raise InvalidValueError(
            f"{field} must be 1-64 characters of a-z, 0-9, '_', '.', ':' or '-' starting with a "
            f"letter; got {value!r}"
        )
    return value


def validate_name(value: str, field: str, max_length: int = 128) -> str:
    """A non-blank label (task, robot, mode, operator name) of at most ``max_length`` chars."""
    if not isinstance(value, str) or not value.strip() or len(value) > max_length:
        raise InvalidValueError(
            f"{field} must be a non-blank string of at most {max_length} characters; got {value!r}"
        )
    return value
