import pytest

from storage.db.vocabulary import (
    ControlSource,
    EpisodeStatus,
    parse_enum,
    validate_identifier,
    validate_name,
    validate_trigger,
)
from storage.errors import InvalidValueError, StorageError


@pytest.mark.parametrize(
    "trigger",
    [
        "manual",
        "switcher",
        "failure:object_dropped",
        "failure:timeout",
        "takeover:button",
        "takeover:motion",
    ],
)
def test_documented_triggers_are_accepted(trigger: str) -> None:
    assert validate_trigger(trigger) == trigger


@pytest.mark.parametrize(
    "trigger",
    ["", "Manual", "takeover:voice", "failure:", "failure:Has Space", "switcher ", "policy", 3],
)
def test_other_triggers_are_refused(trigger: object) -> None:
    with pytest.raises(InvalidValueError, match="trigger"):
        validate_trigger(trigger)  # type: ignore[arg-type]


def test_control_sources_match_the_provenance_vocabulary() -> None:
    assert {source.value for source in ControlSource} == {
        "human",
        "policy:grasp",
        "policy:task",
        "human:correction",
        "hold",
        "policy:hand",
    }


def test_parse_enum_names_the_field_and_the_allowed_values() -> None:
    assert parse_enum(EpisodeStatus, "failed", "status") is EpisodeStatus.FAILED
    with pytest.raises(InvalidValueError, match=r"status must be one of running, succeeded"):
        parse_enum(EpisodeStatus, "done", "status")


def test_identifiers_and_names_are_validated() -> None:
    assert validate_identifier("task:pick_place", "kind") == "task:pick_place"
    for bad in ("", "Grasp", "9lives", "a" * 65, None):
        with pytest.raises(StorageError):
            validate_identifier(bad, "kind")  # type: ignore[arg-type]
    assert validate_name("Pick & Place", "task") == "Pick & Place"
    for bad in ("", "   ", "x" * 129, 5):
        with pytest.raises(InvalidValueError):
            validate_name(bad, "task")  # type: ignore[arg-type]


def test_the_index_uses_the_shared_enums_not_copies() -> None:
    import protocol.vocabulary as shared
    import storage.db as db
    import storage.db.vocabulary as index

    for name in ("SessionStatus", "EpisodeStatus", "EpisodeOutcome", "ControlSource",
                 "EventKind", "TrainingRunStatus", "TRIGGER_PATTERN", "FINAL_SESSION_STATUSES"):
        assert getattr(index, name) is getattr(shared, name), name
    for name in ("SessionStatus", "EpisodeStatus", "EpisodeOutcome", "ControlSource",
                 "EventKind", "TrainingRunStatus"):
        assert getattr(db, name) is getattr(shared, name), name


def test_finish_takes_the_decided_outcomes() -> None:
    from storage.db.vocabulary import FINISHED_EPISODE_STATUSES, EpisodeOutcome

    assert FINISHED_EPISODE_STATUSES == set(EpisodeOutcome) - {EpisodeOutcome.INTERRUPTED}
