"""``/api/v1/stats``: aggregate statistics of the episodes a selection picks, grouped by
operator, task, robot, mode, policy version or day (`storage.db.stats`: what each figure is).

The selection is `GET /api/v1/episodes`'s (same parameters, same default of leaving excluded
episodes out), so a figure here is a figure over the episodes that list shows.
"""

from __future__ import annotations

import asyncio
from typing import Annotated, Literal

from fastapi import APIRouter, Query
from pydantic import BaseModel, Field

from server.api.deps import DatabaseDep
from server.api.episode_selection import EpisodeSelection, visible_to
from server.api.errors import error_responses
from server.auth.dependencies import Reader
from storage.db.stats import GROUPS, GroupStats, episode_stats

router = APIRouter(prefix="/stats", tags=["statistics"])
GroupBy = Literal[GROUPS]  # type: ignore[valid-type]


class GroupOut(BaseModel):
    key: str | None = Field(description="The group's operator, task, robot, mode, policy "
                                        "version (`kind@version`) or UTC day (`YYYY-MM-DD`); "
                                        "null: none (no operator, no policy drove).")
    episodes: int
    succeeded: int
    success_rate: float | None
    mean_success_s: float | None = Field(description="Mean wall-clock seconds of a "
                                                     "successful episode.")
    steps: int
    human_steps: int
    human_share: float | None = Field(description="Share of steps a human source drove.")
    switches_per_episode: dict[str, float] = Field(
        description="Control switches (segments after the first) per episode, by trigger.")
    interventions_per_episode: dict[str, float] = Field(
        description="Switches to a human source per episode, by trigger.")
    episode_hours: float = Field(description="Hours of episode wall time.")
    successes_per_operator_hour: float | None = Field(
        description="Successful trajectories per hour of episode wall time.")


class StatsOut(BaseModel):
    group_by: str
    groups: list[GroupOut]


def _out(stats: GroupStats) -> GroupOut:
    return GroupOut(key=stats.key, episodes=stats.episodes, succeeded=stats.succeeded,
                    success_rate=stats.success_rate, mean_success_s=stats.mean_success_s,
                    steps=stats.steps, human_steps=stats.human_steps,
                    human_share=stats.human_share,
                    switches_per_episode=stats.per_episode(stats.switches),
                    interventions_per_episode=stats.per_episode(stats.interventions),
                    episode_hours=stats.episode_seconds / 3600.0,
                    successes_per_operator_hour=stats.successes_per_operator_hour)


@router.get("", response_model=StatsOut, responses=error_responses(422))
async def statistics(
    principal: Reader,
    database: DatabaseDep,
    selection: EpisodeSelection,
    group_by: Annotated[GroupBy, Query(description="What to group by.")] = "task",
) -> StatsOut:
    """Success rate, time per success, human share, switches and interventions per episode by
    trigger, and successes per operator-hour, per group, sorted by key (null last)."""
    if not visible_to(selection, principal):  # not reached by trainers and admins; kept
        return StatsOut(group_by=group_by, groups=[])
    criteria = selection.criteria(principal, limit=None)

    def query() -> list[GroupStats]:
        with database.read() as tx:
            return episode_stats(tx, criteria, group_by)

    return StatsOut(group_by=group_by, groups=[_out(g) for g in await asyncio.to_thread(query)])
