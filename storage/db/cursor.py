"""Cursor (keyset) pagination: a page continues after the last row of the page before.

Unlike an offset, a cursor stays right while rows are added in front of it (new episodes
arrive newest first) and costs the same on page 100 as on page 1: the query seeks past the
cursor's (sort value, id) on the sorted column's index. A cursor is opaque to clients: the
base64url of ``{"sort", "value", "id"}``; one made for another sort order is refused.

NULLs sort last in both directions (as `storage.db.episodes` orders them), so after a non-NULL
value come the larger (smaller) values, its ties of larger (smaller) id, then every NULL; after
a NULL, only the NULLs of larger (smaller) id.
"""

from __future__ import annotations

import base64
import binascii
import json
import uuid
from dataclasses import dataclass
from datetime import datetime
from enum import StrEnum
from typing import Any

from sqlalchemy import ColumnElement, and_, or_

from storage.db.filters import sort_key
from storage.errors import InvalidFilterError


@dataclass(frozen=True)
class Cursor:
    """The position after a row: the sort it was made for, the row's sort value and id."""

    sort: str
    value: Any
    id: uuid.UUID


def encode_cursor(sort: str, value: object, row_id: uuid.UUID) -> str:
    """The opaque text of the position after the row with this sort value and id."""
    if isinstance(value, datetime):
        value = {"t": value.isoformat()}
    elif isinstance(value, StrEnum):  # an enum column
        value = value.value
    payload = json.dumps({"sort": sort, "value": value, "id": str(row_id)},
                         separators=(",", ":"))
    return base64.urlsafe_b64encode(payload.encode()).decode().rstrip("=")


def decode_cursor(text: str, sort: str) -> Cursor:
    """The cursor ``text`` names, checked to be one of the ``sort`` order."""
    try:
        padded = text + "=" * (-len(text) % 4)
        payload = json.loads(base64.urlsafe_b64decode(padded.encode("ascii")))
        made_for, value, row_id = payload["sort"], payload["value"], uuid.UUID(payload["id"])
        if isinstance(value, dict):
            value = datetime.fromisoformat(value["t"])
    except (ValueError, KeyError, TypeError, UnicodeError, binascii.Error):
        raise InvalidFilterError(f"cursor {text[:40]!r} is not a cursor this server made "
                                 "(pass next_cursor of the previous page as it came)") from None
    if made_for != sort:
        raise InvalidFilterError(f"cursor was made for sort {made_for!r}, not {sort!r}: "
                                 "start again without a cursor when changing the order")
    return Cursor(sort=sort, value=value, id=row_id)


def after(column: Any, id_column: Any, cursor: Cursor) -> ColumnElement[bool]:
    """The condition "this row comes after ``cursor``" for ``column`` sorted as the cursor's
    sort says, NULLs last, ties by ``id_column`` in the same direction."""
    _, descending = sort_key(cursor.sort)
    beyond_id = id_column < cursor.id if descending else id_column > cursor.id
    if cursor.value is None:
        return and_(column.is_(None), beyond_id)
    beyond = column < cursor.value if descending else column > cursor.value
    return or_(beyond, and_(column == cursor.value, beyond_id), column.is_(None))
