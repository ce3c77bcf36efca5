"""Aggregate statistics over the episodes an `EpisodeFilter` selects, grouped by one key.

Per group: episodes, successes and the success rate; the mean wall-clock time of a successful
episode; the human share of steps (overall source ``human`` or ``human:*``, over closed
segments); control switches (every segment after an episode's first) and interventions (the
switches to a human source) per episode, by trigger; and successful trajectories per
operator-hour, where an operator-hour is an hour of episode wall time (``ended_at -
started_at``; the resets between episodes are not in the index, so this is an upper bound of
what a stopwatch over the session would give).

Everything is aggregated in the database (three grouped queries, whatever the number of
episodes), so a statistics request costs about what a page of the list does.

Grouped by ``policy_version``, an episode counts once for every policy version that drove one of
its segments; episodes no policy drove form the group ``None``. ``day`` is the UTC date of the
episode's start.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sqlalchemy import Integer, String, case, cast, func, select
from sqlalchemy.sql import ColumnElement

from storage.db.database import Transaction
from storage.db.episodes import where_matching
from storage.db.filters import EpisodeFilter
from storage.db.models import CollectionSession, ControlSegment, EpisodeRow, Operator, PolicyVersion
from storage.db.vocabulary import HUMAN_SOURCES, EpisodeStatus
from storage.errors import InvalidFilterError

GROUPS = ("operator", "task", "robot", "mode", "policy_version", "day")


@dataclass
class GroupStats:
    key: str | None
    episodes: int = 0
    succeeded: int = 0
    steps: int = 0
    human_steps: int = 0
    success_seconds: float = 0.0
    episode_seconds: float = 0.0
    switches: dict[str, int] = field(default_factory=dict)
    interventions: dict[str, int] = field(default_factory=dict)

    @property
    def success_rate(self) -> float | None:
        return self.succeeded / self.episodes if self.episodes else None

    @property
    def mean_success_s(self) -> float | None:
        return self.success_seconds / self.succeeded if self.succeeded else None

    @property
    def human_share(self) -> float | None:
        return self.human_steps / self.steps if self.steps else None

    @property
    def successes_per_operator_hour(self) -> float | None:
        hours = self.episode_seconds / 3600.0
        return self.succeeded / hours if hours > 0 else None

    def per_episode(self, counts: dict[str, int]) -> dict[str, float]:
        return {trigger: n / self.episodes for trigger, n in sorted(counts.items())} \
            if self.episodes else {}


def _seconds(dialect: str) -> ColumnElement[Any]:
    if dialect == "postgresql":
        return func.extract("epoch", EpisodeRow.ended_at - EpisodeRow.started_at)
    # SQLite keeps UTC wall time as text: julianday() reads it.
    return (func.julianday(EpisodeRow.ended_at) - func.julianday(EpisodeRow.started_at)) * 86400.0


def _day(dialect: str) -> ColumnElement[Any]:
    if dialect == "postgresql":
        return cast(func.date(func.timezone("UTC", EpisodeRow.started_at)), String)
    return func.date(EpisodeRow.started_at)


def _grouped(query: Any, group_by: str, dialect: str) -> tuple[Any, Any]:
    """``query`` (over episodes) joined to what the key needs, and the key."""
    if group_by in ("task", "robot", "mode"):
        return query, getattr(EpisodeRow, group_by)
    if group_by == "day":
        return query, _day(dialect)
    if group_by == "operator":
        query = (query.outerjoin(CollectionSession, CollectionSession.id == EpisodeRow.session_id)
                 .outerjoin(Operator, Operator.id == CollectionSession.operator_id))
        return query, Operator.name
    versions = (select(ControlSegment.episode_id.label("episode_id"),
                       (PolicyVersion.kind + "@" + cast(PolicyVersion.version, String))
                       .label("label"))
                .join(PolicyVersion, PolicyVersion.id == ControlSegment.policy_version_id)
                .distinct().cte("versions").prefix_with("MATERIALIZED"))
    return query.outerjoin(versions, versions.c.episode_id == EpisodeRow.id), versions.c.label


def episode_stats(tx: Transaction, criteria: EpisodeFilter, group_by: str) -> list[GroupStats]:
    """One `GroupStats` per key value, sorted by key (``None`` last)."""
    if group_by not in GROUPS:
        raise InvalidFilterError(f"group_by must be one of {', '.join(GROUPS)}; got {group_by!r}")
    dialect = tx.get_bind().dialect.name
    criteria = criteria.without_page()
    seconds = _seconds(dialect)
    success = EpisodeRow.status == EpisodeStatus.SUCCEEDED
    timed = EpisodeRow.ended_at.is_not(None)
    groups: dict[str | None, GroupStats] = {}

    def group(key: object) -> GroupStats:
        name = None if key is None else str(key)
        return groups.setdefault(name, GroupStats(name))

    episodes, key = _grouped(select().select_from(EpisodeRow), group_by, dialect)
    episodes = where_matching(episodes.add_columns(
        key, func.count(),
        func.sum(case((success, 1), else_=0)),
        func.sum(EpisodeRow.step_count),
        func.sum(case((success & timed, seconds), else_=0.0)),
        func.sum(case((timed, seconds), else_=0.0)),
    ), criteria).group_by(key)
    rows: Any = tx.execute(episodes)
    for name, count, succeeded, steps, success_s, total_s in rows:
        stats = group(name)
        stats.episodes, stats.succeeded, stats.steps = int(count), int(succeeded or 0), \
            int(steps or 0)
        stats.success_seconds, stats.episode_seconds = float(success_s or 0), float(total_s or 0)

    # One pass over the segments gives the human steps and the switches by trigger: per
    # (key, trigger, is a switch, to a human) the count and the closed steps. The episodes are
    # chosen (and keyed) first, once each, not once per segment.
    chosen, key = _grouped(select(EpisodeRow.id.label("episode_id")), group_by, dialect)
    chosen = where_matching(chosen.add_columns(key.label("key")), criteria).cte("chosen")
    chosen = chosen.prefix_with("MATERIALIZED")  # filter each episode once, not per segment
    human = ControlSegment.source.in_(HUMAN_SOURCES)
    switch = ControlSegment.ordinal > 0
    closed = cast(func.coalesce(ControlSegment.end_step - ControlSegment.start_step, 0), Integer)
    segments = (select(chosen.c.key, ControlSegment.trigger, switch, human, func.count(),
                       func.sum(closed))
                .select_from(ControlSegment)
                .join(chosen, chosen.c.episode_id == ControlSegment.episode_id)
                .group_by(chosen.c.key, ControlSegment.trigger, switch, human))
    for name, trigger, is_switch, to_human, count, steps in tx.execute(segments):
        stats = group(name)
        if to_human:
            stats.human_steps += int(steps or 0)
        if is_switch:
            stats.switches[trigger] = stats.switches.get(trigger, 0) + int(count)
            if to_human:
                stats.interventions[trigger] = int(count)
    return sorted(groups.values(), key=lambda g: (g.key is None, g.key or ""))


__all__ = ["GROUPS", "GroupStats", "episode_stats"]
