import uuid
from datetime import UTC, datetime, timedelta, timezone

import pytest

from storage.db import ControlSource, EpisodeFilter, EpisodeStatus, SessionFilter, SessionStatus
from storage.errors import InvalidFilterError, StorageError

T = datetime(2025, 1, 2, 3, 4, 5, tzinfo=UTC)


def test_statuses_given_as_strings_become_enums_without_duplicates() -> None:
    criteria = EpisodeFilter(status=("failed", EpisodeStatus.SUCCEEDED, "failed"))  # type: ignore[arg-type]
    assert criteria.status == (EpisodeStatus.FAILED, EpisodeStatus.SUCCEEDED)
    assert EpisodeFilter(status="aborted").status == (EpisodeStatus.ABORTED,)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("status", ("done",), "status must be one of"),
        ("control_source", "robot", "control_source must be one of"),
        ("sort", "duration", "sort must be one of"),
        ("sort", "--started_at", "sort must be one of"),
        ("limit", 0, "limit must be"),
        ("limit", 10_001, "limit must be"),
        ("limit", True, "limit must be"),
        ("offset", -1, "offset must be"),
        ("started_after", datetime(2025, 1, 1), "time-zone aware"),
        ("started_before", "yesterday", "must be a datetime"),
        ("task", "  ", "non-blank"),
        ("session_id", "not-a-uuid", "must be a UUID"),
    ],
)
def test_bad_values_raise_a_filter_error_naming_the_field(
    field: str, value: object, message: str
) -> None:
    with pytest.raises(InvalidFilterError, match=message):
        EpisodeFilter(**{field: value})  # type: ignore[arg-type]


def test_filter_errors_are_storage_errors_and_value_errors() -> None:
    with pytest.raises(StorageError):
        SessionFilter(status=("gone",))  # type: ignore[arg-type]
    assert issubclass(InvalidFilterError, ValueError)


def test_an_empty_or_inverted_time_range_is_refused() -> None:
    with pytest.raises(InvalidFilterError, match="must be before"):
        EpisodeFilter(started_after=T, started_before=T)
    with pytest.raises(InvalidFilterError, match="must be before"):
        SessionFilter(created_after=T, created_before=T - timedelta(seconds=1))


def test_from_mapping_parses_query_strings() -> None:
    session = uuid.uuid4()
    criteria = EpisodeFilter.from_mapping(
        {
            "task": "stack",
            "status": "succeeded, failed",
            "control_source": "human:correction",
            "session_id": str(session),
            "started_after": "2025-01-02T03:04:05Z",
            "started_before": "2025-01-03T00:00:00+02:00",
            "limit": "25",
            "offset": "50",
            "sort": "step_count",
        }
    )
    assert criteria.task == "stack"
    assert criteria.status == (EpisodeStatus.SUCCEEDED, EpisodeStatus.FAILED)
    assert criteria.control_source is ControlSource.HUMAN_CORRECTION
    assert criteria.session_id == session
    assert criteria.started_after == T
    assert criteria.started_before == datetime(2025, 1, 3, tzinfo=timezone(timedelta(hours=2)))
    assert (criteria.limit, criteria.offset, criteria.sort) == (25, 50, "step_count")


@pytest.mark.parametrize("limit", ["all", "none", "", None])
def test_from_mapping_limit_all_means_no_limit(limit: object) -> None:
    assert EpisodeFilter.from_mapping({"limit": limit}).limit is None


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"taks": "stack"}, "unknown filter field"),
        ({"limit": "ten"}, "limit must be an integer"),
        ({"started_after": "2025-13-40"}, "ISO 8601"),
        ({"started_after": "2025-01-01T00:00:00"}, "time-zone aware"),
        ({"operator_id": "42"}, "must be a UUID"),
        ({"status": "succeeded,lost"}, "status must be one of"),
    ],
)
def test_from_mapping_refuses_bad_strings(values: dict[str, object], message: str) -> None:
    with pytest.raises(InvalidFilterError, match=message):
        EpisodeFilter.from_mapping(values)


def test_to_dict_round_trips_through_from_mapping() -> None:
    criteria = EpisodeFilter(
        task="insertion",
        operator="alice",
        dataset_id=uuid.uuid4(),
        status=(EpisodeStatus.INTERRUPTED,),
        control_source=ControlSource.POLICY_GRASP,
        started_after=T,
        limit=None,
        offset=3,
        sort="-ended_at",
    )
    assert EpisodeFilter.from_mapping(criteria.to_dict()) == criteria
    sessions = SessionFilter(mode="assisted", status=(SessionStatus.RUNNING,), created_before=T)
    assert SessionFilter.from_mapping(sessions.to_dict()) == sessions


def test_without_page_keeps_criteria_and_drops_paging() -> None:
    criteria = EpisodeFilter(task="stack", limit=5, offset=10)
    assert criteria.without_page() == EpisodeFilter(task="stack", limit=None, offset=0)
