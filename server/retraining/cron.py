"""A 5-field cron expression (minute hour day-of-month month day-of-week), in UTC.

No cron library is installed, and the form needed is small: each field is ``*``, a number, a
range ``a-b``, a step ``*/n`` or ``a-b/n``, or a comma-separated list of those; day-of-week is
0-7 with 0 and 7 both Sunday. As in Vixie cron, when both day-of-month and day-of-week are
restricted a day matches if either does. Names (``mon``, ``jan``) and ``@daily``-style
shortcuts are not accepted: a typo is refused with the field it is in rather than guessed at.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime, timedelta

_FIELDS = (("minute", 0, 59), ("hour", 0, 23), ("day of month", 1, 31), ("month", 1, 12),
           ("day of week", 0, 7))
LOOKBACK = timedelta(days=7)
"""How far back `CronExpression.latest_slot` looks for a missed slot (a server down for longer
runs the latest slot of the last week, once)."""


class CronError(ValueError):
    """An expression that is not a 5-field cron expression; the message says which field."""


def _field(text: str, name: str, low: int, high: int) -> frozenset[int]:
    values: set[int] = set()
    for part in text.split(","):
        body, _, step_text = part.partition("/")
        try:
            step = int(step_text) if step_text else 1
            if body == "*":
                start, end = low, high
            elif "-" in body:
                first, _, last = body.partition("-")
                start, end = int(first), int(last)
            else:
                start = end = int(body)
                if step_text:
                    end = high
        except ValueError:
            raise CronError(f"cron {name} field {text!r}: {part!r} is not *, N, A-B or a step "
                            "of those") from None
        if step < 1 or start < low or end > high or start > end:
            raise CronError(f"cron {name} field {text!r}: {part!r} is outside {low}-{high} "
                            "or has a step below 1")
        values.update(range(start, end + 1, step))
    return frozenset(values)


@dataclass(frozen=True)
class CronExpression:
    text: str
    minutes: frozenset[int]
    hours: frozenset[int]
    days: frozenset[int]
    months: frozenset[int]
    weekdays: frozenset[int]  # 0 = Sunday
    any_day: bool
    any_weekday: bool

    @classmethod
    def parse(cls, text: str) -> CronExpression:
        if not isinstance(text, str):
            raise CronError(f"a cron expression is a string, not {text!r}")
        parts = text.split()
        if len(parts) != len(_FIELDS):
            raise CronError(f"a cron expression has 5 fields (minute hour day-of-month month "
                            f"day-of-week); {text!r} has {len(parts)}")
        sets = [_field(part, *spec) for part, spec in zip(parts, _FIELDS, strict=True)]
        weekdays = frozenset(d % 7 for d in sets[4])
        return cls(" ".join(parts), sets[0], sets[1], sets[2], sets[3], weekdays,
                   parts[2] == "*", parts[4] == "*")

    def matches(self, moment: datetime) -> bool:
        """Whether the minute of `moment` (UTC) is a slot."""
        at = moment.astimezone(UTC)
        if at.minute not in self.minutes or at.hour not in self.hours \
                or at.month not in self.months:
            return False
        day = at.day in self.days
        weekday = (at.isoweekday() % 7) in self.weekdays
        if self.any_day or self.any_weekday:
            return day and weekday
        return day or weekday

    def latest_slot(self, now: datetime, after: datetime | None = None) -> datetime | None:
        """The latest slot at or before `now` and strictly after `after` (None: within
        `LOOKBACK`), to the minute; None when there is none."""
        moment = now.astimezone(UTC).replace(second=0, microsecond=0)
        floor = now - LOOKBACK if after is None else max(after, now - LOOKBACK)
        while moment > floor:
            if self.matches(moment):
                return moment
            moment -= timedelta(minutes=1)
        return None
