"""The 5-field cron parser: fields, ranges, steps, lists, the day rule, the latest slot."""

from __future__ import annotations

from datetime import UTC, datetime

import pytest

from server.retraining.cron import CronError, CronExpression


def at(text: str) -> datetime:
    return datetime.fromisoformat(text).replace(tzinfo=UTC)


def test_fields_ranges_steps_and_lists() -> None:
    cron = CronExpression.parse("*/15 2-4,22 * * 1-5")
    assert cron.minutes == {0, 15, 30, 45} and cron.hours == {2, 3, 4, 22}
    assert cron.matches(at("2027-03-01T03:45"))  # a Monday
    assert not cron.matches(at("2027-03-01T03:44"))
    assert not cron.matches(at("2027-03-06T03:45"))  # a Saturday
    assert CronExpression.parse("0 0 * * 7").matches(at("2027-03-07T00:00"))  # 7 is Sunday
    assert CronExpression.parse("5/20 * * * *").minutes == {5, 25, 45}


def test_day_of_month_or_day_of_week_when_both_are_restricted() -> None:
    cron = CronExpression.parse("0 12 1 * 0")  # the 1st, or any Sunday
    assert cron.matches(at("2027-03-01T12:00"))  # Monday the 1st
    assert cron.matches(at("2027-03-07T12:00"))  # Sunday the 7th
    assert not cron.matches(at("2027-03-02T12:00"))


def test_latest_slot_after_the_last_fired_one() -> None:
    cron = CronExpression.parse("30 * * * *")
    now = at("2027-03-01T10:10")
    assert cron.latest_slot(now) == at("2027-03-01T09:30")
    assert cron.latest_slot(now, after=at("2027-03-01T09:30")) is None  # fired already
    assert cron.latest_slot(now, after=at("2027-03-01T08:30")) == at("2027-03-01T09:30")


@pytest.mark.parametrize("text, field", [("* * * *", "5 fields"), ("60 * * * *", "minute"),
                                         ("* 1-x * * *", "hour"), ("* * 0 * *", "day of month"),
                                         ("* * * */0 *", "month"), ("@daily", "5 fields")])
def test_bad_expressions_name_the_field(text: str, field: str) -> None:
    with pytest.raises(CronError, match=field):
        CronExpression.parse(text)
