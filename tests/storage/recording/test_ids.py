"""Recording ids: made and parsed in one place, each the other's inverse."""

from __future__ import annotations

import pytest

from storage.recording.errors import InvalidRecordError
from storage.recording.ids import episode_recording_id, parse_episode_recording_id

SESSION = "0190f1a2-0000-7000-8000-00000000000a"


@pytest.mark.parametrize("index", [0, 7, 9999, 12345])
def test_an_id_parses_back_to_its_session_and_index(index: int) -> None:
    made = episode_recording_id(SESSION, index)
    assert made.startswith(f"{SESSION}-") and len(made.rsplit("-", 1)[1]) >= 4
    assert parse_episode_recording_id(made) == (SESSION, index)


def test_the_format_is_four_digits() -> None:
    assert episode_recording_id("s", 3) == "s-0003"


@pytest.mark.parametrize("bad", ["", "nosep", "-0001", "s-", "s-x1", "s-+1"])
def test_what_is_not_an_id_is_refused(bad: str) -> None:
    with pytest.raises(InvalidRecordError):
        parse_episode_recording_id(bad)


@pytest.mark.parametrize(("session", "index"), [("", 0), ("s", -1), ("s", True), ("s", 1.0)])
def test_no_id_for_a_bad_session_or_index(session: str, index: object) -> None:
    with pytest.raises(InvalidRecordError):
        episode_recording_id(session, index)  # type: ignore[arg-type]
