"""Path and query parameter types the routes share, with the rules the schema states.

Every vocabulary here is derived from its one definition: tasks and robots from
`server.catalog` (the sim registry), modes from `server.arbiter`, statuses and control sources
from `storage.db.vocabulary`, sort keys from `storage.db.filters`, event kinds' pattern from
`storage.db.vocabulary.IDENTIFIER_PATTERN`.
"""

from __future__ import annotations

import re
from datetime import UTC, datetime
from typing import Annotated, Any, Literal

from fastapi import Path, Query
from pydantic import AfterValidator, AwareDatetime, BeforeValidator, Field, Strict
from pydantic_core import PydanticCustomError

from server.arbiter import AVAILABLE_MODES
from server.catalog import ROBOTS, TASKS
from storage.db.filters import EPISODE_SORT_KEYS
from storage.db.vocabulary import IDENTIFIER_PATTERN

UUID_PATTERN = (r"^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-"
                r"[0-9a-fA-F]{12}$")
"""A UUID in its hyphenated form (either case; the API answers lower case)."""

NAME_PATTERN = r"^[^\x00]*[^\s\x00][^\x00]*$"
"""A name (operator, object): not blank, no NUL (`storage.db.vocabulary.validate_name`)."""

KIND_PATTERN = f"^(?:{IDENTIFIER_PATTERN.pattern})$"
"""An event kind: 1-64 characters of a-z, 0-9, ``_.:-``, starting with a letter."""

MAX_NAME_LENGTH = 128
MAX_OFFSET = 2**31 - 1
"""The largest ``offset`` any list accepts (beyond it no page can hold anything)."""

TaskName = Literal[TASKS]  # type: ignore[valid-type]
RobotName = Literal[ROBOTS]  # type: ignore[valid-type]
ModeName = Literal[AVAILABLE_MODES]  # type: ignore[valid-type]
_EPISODE_SORTS = tuple(f"{sign}{key}" for key in sorted(EPISODE_SORT_KEYS) for sign in ("-", ""))
EpisodeSort = Literal[_EPISODE_SORTS]  # type: ignore[valid-type]

_UUID = re.compile(UUID_PATTERN)


def matching(pattern: str, what: str) -> AfterValidator:
    """Checks a string against `pattern` (which the parameter's schema states), refusing with
    "must be <what>" rather than pydantic's "String should match pattern '<regex>'"."""
    compiled = re.compile(pattern)

    def check(value: str | None) -> str | None:
        if value is not None and not compiled.fullmatch(value):
            raise ValueError(f"must be {what}, got {value!r}")
        return value

    return AfterValidator(check)


def _uuid(value: str | None) -> str | None:
    """The id in lower case (as the index and the live sessions hold it)."""
    if value is None:
        return None
    if not _UUID.fullmatch(value):
        raise ValueError(f"must be a UUID (8-4-4-4-12 hex digits), got {value!r}")
    return value.lower()


def check_name(value: str | None) -> str | None:
    """`storage.db.vocabulary.validate_name`'s rule (no NUL besides: PostgreSQL refuses it)."""
    if value is not None and (not value.strip() or "\x00" in value):
        raise ValueError(f"must be a name: not blank, no NUL; got {value!r}")
    return value


def _uuid_rules(what: str) -> dict[str, Any]:
    # The rule is stated in the schema and checked by `_uuid`, whose message beats pydantic's
    # "String should match pattern '^[0-9a-fA-F]{8}-...'".
    return {"description": f"{what} (a UUID).",
            "json_schema_extra": {"pattern": UUID_PATTERN, "format": "uuid"}}


SessionId = Annotated[str, Path(**_uuid_rules("Session id, as `POST /api/v1/sessions` answers "
                                              "it")), AfterValidator(_uuid)]
EpisodeId = Annotated[str, Path(**_uuid_rules("Episode id, as `GET /api/v1/episodes` lists "
                                              "it")), AfterValidator(_uuid)]
KeyId = Annotated[str, Path(**_uuid_rules("API key id, as `GET /api/v1/keys` lists it")),
                  AfterValidator(_uuid)]
SessionIdFilter = Annotated[str | None, Query(**_uuid_rules("Only the episodes of this "
                                                            "session")), AfterValidator(_uuid)]

OperatorFilter = Annotated[str | None, Query(
    min_length=1, max_length=MAX_NAME_LENGTH, json_schema_extra={"pattern": NAME_PATTERN},
    description="Only those of the operator with this name (not blank)."),
    AfterValidator(check_name)]

Offset = Annotated[int, Query(ge=0, le=MAX_OFFSET, description="Skip this many first.")]


def _json_integer(value: object) -> object:
    if isinstance(value, bool | str):
        raise PydanticCustomError("int_type", "Input should be a valid integer")
    return value


Seed = Annotated[int, Strict(False), Field(ge=0, le=2**31 - 1), BeforeValidator(_json_integer)]
"""A seed in a (strict) body: a JSON integer, ``3.0`` too (JSON Schema's integers include it),
but never ``true`` or ``"3"``."""


RFC3339 = re.compile(r"\d{4}-\d{2}-\d{2}[Tt ]\d{2}:\d{2}:\d{2}(\.\d+)?([Zz]|[+-]\d{2}:\d{2})",
                     re.ASCII)


def _rfc3339(value: object) -> object:
    """Only the RFC 3339 form (pydantic alone would also take dates and Unix timestamps)."""
    if isinstance(value, str) and not RFC3339.fullmatch(value):
        raise ValueError("must be an RFC 3339 date-time with a time zone, e.g. "
                         "2026-01-05T09:00:00Z")
    return value


def _utc(value: datetime | None) -> datetime | None:
    """The time in UTC; one that does not exist there (``0001-01-01T00:00:00+01:00``) is
    invalid."""
    if value is None:
        return None
    try:
        return value.astimezone(UTC)
    except OverflowError:
        raise ValueError("time is out of range once converted to UTC") from None


_TIME = " An RFC 3339 date-time with a time zone."
StartedAfter = Annotated[AwareDatetime | None, BeforeValidator(_rfc3339), AfterValidator(_utc),
                         Query(description="Only episodes started at or after this time." + _TIME)]
StartedBefore = Annotated[AwareDatetime | None, BeforeValidator(_rfc3339), AfterValidator(_utc),
                          Query(description="Only episodes started before this time (which must "
                                            "be after `started_after`)." + _TIME)]
CreatedAfter = Annotated[AwareDatetime | None, BeforeValidator(_rfc3339), AfterValidator(_utc),
                         Query(description="Only sessions created at or after this time." + _TIME)]
CreatedBefore = Annotated[AwareDatetime | None, BeforeValidator(_rfc3339), AfterValidator(_utc),
                          Query(description="Only sessions created before this time (which must "
                                            "be after `created_after`)." + _TIME)]
