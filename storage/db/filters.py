"""Filters that select sessions and episodes: one object shared by the REST API and exports.

``EpisodeFilter`` is what ``GET /api/v1/episodes``, ``tandem export`` and dataset building all
pass to :func:`storage.db.episodes.list_episodes`, so "the episodes I see in the API" and "the
episodes I exported" are the same set by construction. Build one from typed values, or from
strings (query parameters, CLI flags) with :meth:`EpisodeFilter.from_mapping`; bad values raise
:class:`storage.errors.InvalidFilterError` naming the field.
"""

from __future__ import annotations

import dataclasses
import re
import uuid
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from enum import StrEnum
from typing import Any, TypeVar

from storage.db.vocabulary import IDENTIFIER_PATTERN, ControlSource, EpisodeStatus, SessionStatus
from storage.errors import InvalidFilterError, InvalidValueError

MAX_LIMIT = 10_000  # one page; exports that want everything pass limit=None
E = TypeVar("E", bound=StrEnum)

EPISODE_SORT_KEYS = frozenset({"started_at", "ended_at", "step_count", "task", "robot", "status",
                               "mode", "sim_duration_s"})
TAG_PATTERN = re.compile(r"[a-z0-9][a-z0-9_.:-]{0,63}")
"""A review tag: 1-64 characters of a-z, 0-9, ``_.:-``, starting with a letter or digit."""
QUALITY_FLAGS = ("motionless", "jerky", "input_gap", "loop_overrun")
"""The automatic quality flags (`storage.recording.quality`)."""


class Excluded(StrEnum):
    """What a selection does with the episodes a reviewer tagged ``exclude``.

    The default of every `EpisodeFilter` is ``omit``: the REST lists, ``tandem export`` and
    dataset freezes leave excluded episodes out unless they ask for them, so an excluded
    episode never enters training by accident. ``include`` takes them too (the dashboard's
    browser), ``only`` takes nothing else (reviewing the excluded).
    """

    OMIT = "omit"
    INCLUDE = "include"
    ONLY = "only"
SESSION_SORT_KEYS = frozenset({"created_at", "started_at", "ended_at", "task", "robot", "status"})


@dataclass(frozen=True, kw_only=True)
class EpisodeFilter:
    """Which episodes, in what order, which page. Every criterion given must hold (AND).

    - ``status``: any of these statuses (empty: all).
    - ``control_source``: episodes with at least one control segment from this source, as
      the overall source or as the arm's or the hand's, e.g. ``human:correction`` for the
      DAgger corrections, ``policy:hand`` for the steps the copilot's hand policy drove.
    - ``started_after`` (inclusive) / ``started_before`` (exclusive): aware datetimes.
    - ``operator`` is the operator's name; ``operator_id`` their id.
    - ``sort``: a key from ``EPISODE_SORT_KEYS``, ``-`` in front for descending; ties are
      broken by id, so pages never overlap or skip rows.
    - ``limit``: at most this many rows (``None``: all); ``offset``: skip this many first.

    Review and quality (`storage.db.review`, `storage.db.quality`):

    - ``excluded``: `Excluded`; **the default, ``omit``, leaves out the episodes tagged
      ``exclude``** (so a dataset frozen from a default filter never holds one).
    - ``rewound``: `Excluded`, for the branches a rewind abandoned (status ``rewound``, or an
      episode another one was rewound from: one that failed and was then rewound); **the
      default, ``omit``, leaves them out**, so training reads, exports and dataset freezes
      take the branch that continued instead. ``include`` takes them too, ``only`` only them;
      a ``status`` naming ``rewound`` takes those it names.
    - ``tags``: episodes carrying every one of these tags; ``failure_reason``: the reviewer's.
    - ``quality_flags``: episodes on which every one of these flags was raised.

    Control, from the control segments:

    - ``policy_version``: a policy version's label ``kind@version`` drove at least one segment.
    - ``min_interventions`` / ``max_interventions``: how many times control passed to a human
      source (``human``, ``human:correction``) after the first segment, both bounds inclusive.
    - ``min_human_share`` / ``max_human_share``: the share (0-1) of the episode's steps whose
      overall source was a human one, bounds inclusive (an episode of no steps has share 0).
    """

    task: str | None = None
    robot: str | None = None
    mode: str | None = None
    operator: str | None = None
    operator_id: uuid.UUID | None = None
    session_id: uuid.UUID | None = None
    dataset_id: uuid.UUID | None = None
    status: tuple[EpisodeStatus, ...] = field(default=())
    control_source: ControlSource | None = None
    started_after: datetime | None = None
    started_before: datetime | None = None
    excluded: Excluded = Excluded.OMIT
    rewound: Excluded = Excluded.OMIT
    tags: tuple[str, ...] = field(default=())
    failure_reason: str | None = None
    quality_flags: tuple[str, ...] = field(default=())
    policy_version: str | None = None
    min_interventions: int | None = None
    max_interventions: int | None = None
    min_human_share: float | None = None
    max_human_share: float | None = None
    sort: str = "-started_at"
    limit: int | None = 100
    offset: int = 0

    def __post_init__(self) -> None:
        _check_strings(self, ("task", "robot", "mode", "operator", "failure_reason"))
        _check_uuids(self, ("operator_id", "session_id", "dataset_id"))
        _set(self, "excluded", _enum(Excluded, self.excluded, "excluded"))
        _set(self, "rewound", _enum(Excluded, self.rewound, "rewound"))
        _check_review(self)
        _set(self, "status", _enum_tuple(EpisodeStatus, self.status, "status"))
        if self.control_source is not None:
            _set(
                self, "control_source", _enum(ControlSource, self.control_source, "control_source")
            )
        _check_time_range(self, "started_after", "started_before")
        _check_page(self, EPISODE_SORT_KEYS)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> EpisodeFilter:
        """Parse string values (query parameters, CLI flags); ``status`` may be comma-separated.

        Unknown keys are refused so that a typo never silently widens the selection.
        """
        return _from_mapping(cls, values)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict that :meth:`from_mapping` turns back into an equal filter."""
        return _to_dict(self)

    def without_page(self) -> EpisodeFilter:
        """The same criteria with no limit or offset (for counting, or selecting everything)."""
        return dataclasses.replace(self, limit=None, offset=0)


@dataclass(frozen=True, kw_only=True)
class SessionFilter:
    """Which sessions, in what order, which page; same rules as :class:`EpisodeFilter`.

    ``created_after`` (inclusive) / ``created_before`` (exclusive) bound the creation time.
    """

    task: str | None = None
    robot: str | None = None
    mode: str | None = None
    operator: str | None = None
    operator_id: uuid.UUID | None = None
    status: tuple[SessionStatus, ...] = field(default=())
    created_after: datetime | None = None
    created_before: datetime | None = None
    sort: str = "-created_at"
    limit: int | None = 100
    offset: int = 0

    def __post_init__(self) -> None:
        _check_strings(self, ("task", "robot", "mode", "operator"))
        _check_uuids(self, ("operator_id",))
        _set(self, "status", _enum_tuple(SessionStatus, self.status, "status"))
        _check_time_range(self, "created_after", "created_before")
        _check_page(self, SESSION_SORT_KEYS)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> SessionFilter:
        """Parse string values; see :meth:`EpisodeFilter.from_mapping`."""
        return _from_mapping(cls, values)

    def to_dict(self) -> dict[str, Any]:
        return _to_dict(self)

    def without_page(self) -> SessionFilter:
        return dataclasses.replace(self, limit=None, offset=0)


def _check_review(instance: EpisodeFilter) -> None:
    tags = _string_tuple(instance.tags, "tags")
    for tag in tags:
        if not TAG_PATTERN.fullmatch(tag):
            raise InvalidFilterError(f"tags: {tag!r} is not a tag (1-64 of a-z, 0-9, '_.:-')")
    _set(instance, "tags", tags)
    flags = _string_tuple(instance.quality_flags, "quality_flags")
    for flag in flags:
        if flag not in QUALITY_FLAGS:
            raise InvalidFilterError(f"quality_flags must be of {', '.join(QUALITY_FLAGS)}; "
                                     f"got {flag!r}")
    _set(instance, "quality_flags", flags)
    label = instance.policy_version
    if label is not None and (not isinstance(label, str)
                              or not re.fullmatch(IDENTIFIER_PATTERN.pattern + "@[1-9][0-9]*",
                                                  label)):
        raise InvalidFilterError(f"policy_version must be kind@version, e.g. grasp@3; "
                                 f"got {label!r}")
    for low, high in (("min_interventions", "max_interventions"),
                      ("min_human_share", "max_human_share")):
        bounds = [getattr(instance, low), getattr(instance, high)]
        for name, value in zip((low, high), bounds, strict=True):
            if value is None:
                continue
            if name.endswith("interventions"):
                if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                    raise InvalidFilterError(f"{name} must be a non-negative integer; "
                                             f"got {value!r}")
            elif isinstance(value, bool) or not isinstance(value, int | float) \
                    or not 0.0 <= value <= 1.0:
                raise InvalidFilterError(f"{name} must be a number from 0 to 1; got {value!r}")
        if None not in bounds and bounds[0] > bounds[1]:
            raise InvalidFilterError(f"{low} ({bounds[0]}) must not exceed {high} ({bounds[1]})")


def _string_tuple(values: object, name: str) -> tuple[str, ...]:
    if values is None:
        return ()
    if isinstance(values, str):
        values = (values,)
    if not isinstance(values, Collection) or not all(isinstance(v, str) for v in values):
        raise InvalidFilterError(f"{name} must be a collection of strings, got {values!r}")
    return tuple(dict.fromkeys(values))


def sort_key(sort: str) -> tuple[str, bool]:
    """``"-started_at"`` -> ``("started_at", True)``: the column and whether descending."""
    return (sort[1:], True) if sort.startswith("-") else (sort, False)


# -- validation helpers -------------------------------------------------------------------------

AnyFilter = EpisodeFilter | SessionFilter
F = TypeVar("F", EpisodeFilter, SessionFilter)


def _set(instance: AnyFilter, name: str, value: object) -> None:
    object.__setattr__(instance, name, value)  # normalising a frozen dataclass in __post_init__


def _check_strings(instance: AnyFilter, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(instance, name)
        if value is not None and (not isinstance(value, str) or not value.strip()):
            raise InvalidFilterError(f"{name} must be a non-blank string, got {value!r}")


def _check_uuids(instance: AnyFilter, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(instance, name)
        if value is not None and not isinstance(value, uuid.UUID):
            _set(instance, name, _parse_uuid(value, name))


def _enum(enum_type: type[E], value: object, name: str) -> E:
    try:
        if not isinstance(value, str):  # a StrEnum has only string values
            raise ValueError(value)
        return enum_type(value)
    except ValueError:
        allowed = ", ".join(member.value for member in enum_type)
        raise InvalidFilterError(f"{name} must be one of {allowed}; got {value!r}") from None


def _enum_tuple(enum_type: type[E], values: object, name: str) -> tuple[E, ...]:
    if values is None:
        return ()
    if isinstance(values, str):  # a single status, not a collection of characters
        values = (values,)
    if not isinstance(values, Collection):
        raise InvalidFilterError(f"{name} must be a status or a collection of them, got {values!r}")
    return tuple(dict.fromkeys(_enum(enum_type, value, name) for value in values))


def _check_time_range(instance: AnyFilter, after: str, before: str) -> None:
    for name in (after, before):
        value = getattr(instance, name)
        if value is None:
            continue
        if not isinstance(value, datetime):
            raise InvalidFilterError(f"{name} must be a datetime, got {value!r}")
        if value.tzinfo is None or value.utcoffset() is None:
            raise InvalidFilterError(
                f"{name} must be time-zone aware, got naive {value.isoformat()}"
            )
    low, high = getattr(instance, after), getattr(instance, before)
    if low is not None and high is not None and low >= high:
        raise InvalidFilterError(
            f"{after} ({low.isoformat()}) must be before {before} ({high.isoformat()})"
        )


def _check_page(instance: AnyFilter, sort_keys: frozenset[str]) -> None:
    if not isinstance(instance.sort, str) or sort_key(instance.sort)[0] not in sort_keys:
        allowed = ", ".join(sorted(sort_keys))
        raise InvalidFilterError(
            f"sort must be one of {allowed} (prefix - for descending); got {instance.sort!r}"
        )
    limit = instance.limit
    if limit is not None and (
        isinstance(limit, bool) or not isinstance(limit, int) or not 1 <= limit <= MAX_LIMIT
    ):
        raise InvalidFilterError(
            f"limit must be an integer from 1 to {MAX_LIMIT} or None; got {limit!r}"
        )
    offset = instance.offset
    if isinstance(offset, bool) or not isinstance(offset, int) or offset < 0:
        raise InvalidFilterError(f"offset must be a non-negative integer; got {offset!r}")


# -- parsing from strings -----------------------------------------------------------------------


def _parse_uuid(value: object, name: str) -> uuid.UUID:
    try:
        return uuid.UUID(str(value))
    except ValueError:
        raise InvalidFilterError(f"{name} must be a UUID, got {value!r}") from None


def _parse_datetime(value: object, name: str) -> datetime:
    if isinstance(value, datetime):
        return value
    try:
        # Accept the "Z" suffix that browsers and JavaScript's toISOString() produce.
        text = str(value).strip()
        return datetime.fromisoformat(text[:-1] + "+00:00" if text.endswith("Z") else text)
    except ValueError:
        raise InvalidFilterError(
            f"{name} must be an ISO 8601 time with a zone, got {value!r}"
        ) from None


def _parse_int(value: object, name: str) -> int:
    if isinstance(value, int) and not isinstance(value, bool):
        return value
    try:
        return int(str(value).strip())
    except ValueError:
        raise InvalidFilterError(f"{name} must be an integer, got {value!r}") from None


def _parse_limit(value: object, name: str) -> int | None:
    if value is None or (isinstance(value, str) and value.strip().lower() in {"", "none", "all"}):
        return None
    return _parse_int(value, name)


def _parse_float(value: object, name: str) -> float:
    if isinstance(value, int | float) and not isinstance(value, bool):
        return float(value)
    try:
        parsed = float(str(value).strip())
    except ValueError:
        raise InvalidFilterError(f"{name} must be a number, got {value!r}") from None
    if parsed != parsed:  # NaN passes no bound
        raise InvalidFilterError(f"{name} must be a number, got {value!r}")
    return parsed


def _parse_list(value: object, name: str) -> object:
    if isinstance(value, str):
        return tuple(part.strip() for part in value.split(",") if part.strip())
    return value


def _identity(value: object, name: str) -> object:
    return value


_PARSERS: dict[str, Callable[[object, str], object]] = {
    "operator_id": _parse_uuid,
    "session_id": _parse_uuid,
    "dataset_id": _parse_uuid,
    "status": _parse_list,
    "started_after": _parse_datetime,
    "started_before": _parse_datetime,
    "created_after": _parse_datetime,
    "created_before": _parse_datetime,
    "limit": _parse_limit,
    "offset": _parse_int,
    "tags": _parse_list,
    "quality_flags": _parse_list,
    "min_interventions": _parse_int,
    "max_interventions": _parse_int,
    "min_human_share": _parse_float,
    "max_human_share": _parse_float,
}


def _from_mapping(cls: type[F], values: Mapping[str, Any]) -> F:
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise InvalidFilterError(
            f"unknown filter field(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}"
        )
    parsed: dict[str, Any] = {}
    for name, value in values.items():
        if value is None and name != "limit":
            continue
        parsed[name] = _PARSERS.get(name, _identity)(value, name)
    try:
        return cls(**parsed)
    except InvalidValueError:
        raise
    except (TypeError, ValueError) as exc:
        raise InvalidFilterError(str(exc)) from None


def _to_dict(instance: AnyFilter) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if isinstance(value, tuple):
            value = [str(member) for member in value]
        elif isinstance(value, uuid.UUID):
            value = str(value)
        elif isinstance(value, datetime):
            value = value.isoformat()
        elif isinstance(value, StrEnum):
            value = value.value
        out[f.name] = value
    return out
