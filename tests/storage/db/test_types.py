from datetime import UTC, datetime, timedelta, timezone

import pytest

from storage.db import Database, get_session
from storage.db.types import require_utc
from storage.errors import InvalidValueError
from tests.storage.db.helpers import new_session


def test_timestamps_come_back_as_aware_utc(database: Database) -> None:
    plus_five = timezone(timedelta(hours=5))
    written = datetime(2025, 6, 1, 17, 30, 15, 123456, tzinfo=plus_five)
    with database.transaction() as tx:
        session_id = new_session(tx, created_at=written).id
    with database.read() as tx:
        read = get_session(tx, session_id).created_at
    assert read.tzinfo is not None and read.utcoffset() == timedelta(0)
    assert read == written  # same instant
    assert read.hour == 12  # 17:30 at +05:00 is 12:30 UTC


def test_json_columns_round_trip_nested_documents(database: Database) -> None:
    config = {"camera": {"fov": 60.5, "size": [640, 480]}, "assist": True, "notes": None}
    with database.transaction() as tx:
        session_id = new_session(tx, config=config).id
    with database.read() as tx:
        assert get_session(tx, session_id).config == config


def test_naive_datetimes_are_refused() -> None:
    with pytest.raises(InvalidValueError, match="time-zone aware"):
        require_utc(datetime(2025, 1, 1), "started_at")
    assert require_utc(datetime(2025, 1, 1, tzinfo=UTC), "x").tzinfo is UTC
