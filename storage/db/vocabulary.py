"""The index's vocabularies: the shared enums, and the checks its repositories apply.

The enums are `protocol.vocabulary`'s (one definition for the wire, the recordings and the
index), re-exported here so that storage code and its callers have one import. Values are
stored as strings with CHECK constraints built from those enums (`storage.db.base.string_enum`),
so the database reads the same as the recordings and the wire protocol.
"""

from __future__ import annotations

import re
from enum import StrEnum
from typing import TypeVar

from protocol.vocabulary import (
    AUTONOMY_MODE,
    EVENT_KIND_PATTERN,
    FINAL_SESSION_STATUSES,
    HUMAN_SOURCES,
    LIVE_SESSION_STATUSES,
    POLICY_SOURCES,
    TRIGGER_PATTERN,
    BodyPart,
    ControlSource,
    EpisodeOutcome,
    EpisodeStatus,
    EventKind,
    ReleaseAction,
    RetrainTrigger,
    Role,
    SessionStatus,
    TrainingRunStatus,
    canonical_event_kind,
    event_kind_spellings,
    is_correction_step,
    is_recorded_trigger,
    part_source_fields,
)
from storage.errors import InvalidValueError

#: What `finish_episode` takes: an outcome someone decided (a crash's ``interrupted`` has its
#: own path, `mark_episode_interrupted`; ``rewound`` is a branch an operator's rewind abandoned).
FINISHED_EPISODE_STATUSES: frozenset[EpisodeStatus] = frozenset(
    {EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED, EpisodeStatus.ABORTED, EpisodeStatus.REWOUND}
)

FINISHED_TRAINING_STATUSES: frozenset[TrainingRunStatus] = frozenset(
    {TrainingRunStatus.SUCCEEDED, TrainingRunStatus.FAILED, TrainingRunStatus.CANCELLED}
)

# Event kinds and policy kinds are open sets of short identifiers, under one rule (the EventKinds
# Tandem writes, and others: takeover...; grasp, switcher, task:pick_place...).
IDENTIFIER_PATTERN: re.Pattern[str] = EVENT_KIND_PATTERN


E = TypeVar("E", bound=StrEnum)


def parse_enum(enum_type: type[E], value: object, field: str) -> E:
    """``value`` as a member of ``enum_type``; anything else is an :class:`InvalidValueError`."""
    if isinstance(value, enum_type):
        return value
    try:
        if not isinstance(value, str):
            raise ValueError(value)
        return enum_type(value)
    except ValueError:
        allowed = ", ".join(member.value for member in enum_type)
        raise InvalidValueError(f"{field} must be one of {allowed}; got {value!r}") from None


def validate_trigger(trigger: str) -> str:
    """``trigger`` unchanged if it is in the trigger vocabulary, else :class:`InvalidValueError`."""
    if not is_recorded_trigger(trigger):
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


__all__ = [
    "FINAL_SESSION_STATUSES",
    "FINISHED_EPISODE_STATUSES",
    "FINISHED_TRAINING_STATUSES",
    "AUTONOMY_MODE",
    "HUMAN_SOURCES",
    "is_correction_step",
    "IDENTIFIER_PATTERN",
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
    "TrainingRunStatus",
    "canonical_event_kind",
    "event_kind_spellings",
    "parse_enum",
    "part_source_fields",
    "validate_identifier",
    "validate_name",
    "validate_trigger",
]
