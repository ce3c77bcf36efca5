"""Automatic quality flags of an episode, as the index keeps them.

The server computes them from the closed recording (`storage.recording.quality`) and stores
them here: ``episode_quality`` holds the statistics and the thresholds in force, one
``episode_quality_flags`` row per flag raised, which `EpisodeFilter.quality_flags` selects on.
Storing again replaces (a recording reconciled twice gets one set of flags).
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from sqlalchemy import delete, select

from storage.db.database import Transaction
from storage.db.filters import QUALITY_FLAGS
from storage.db.models import EpisodeRow
from storage.db.review_models import EpisodeQuality, EpisodeQualityFlag
from storage.db.rows import fetch, json_object
from storage.db.types import utc_now
from storage.errors import InvalidValueError


@dataclass(frozen=True)
class Flag:
    """One raised flag: separate stretches, steps in them, the first step, the worst value."""

    flag: str
    occurrences: int
    steps: int
    first_step: int
    worst: float


def save_quality(tx: Transaction, episode_id: uuid.UUID | str, *, flags: Iterable[Flag],
                 stats: Mapping[str, Any], thresholds: Mapping[str, Any]) -> None:
    episode = fetch(tx, EpisodeRow, episode_id)
    raised = list(flags)
    for flag in raised:
        if flag.flag not in QUALITY_FLAGS:
            raise InvalidValueError(f"unknown quality flag {flag.flag!r}")
    tx.execute(delete(EpisodeQualityFlag).where(EpisodeQualityFlag.episode_id == episode.id))
    row = tx.get(EpisodeQuality, episode.id)
    if row is None:
        row = EpisodeQuality(episode_id=episode.id)
        tx.add(row)
    row.stats = json_object(dict(stats), "stats")
    row.thresholds = json_object(dict(thresholds), "thresholds")
    row.computed_at = utc_now()
    for flag in raised:
        tx.add(EpisodeQualityFlag(episode_id=episode.id, flag=flag.flag,
                                  occurrences=flag.occurrences, steps=flag.steps,
                                  first_step=flag.first_step, worst=flag.worst))
    tx.flush()


def get_quality(tx: Transaction, episode_id: uuid.UUID) -> tuple[EpisodeQuality | None,
                                                                  list[EpisodeQualityFlag]]:
    """The episode's computed quality (None: not computed) and its flags."""
    flags = list(tx.scalars(select(EpisodeQualityFlag)
                            .where(EpisodeQualityFlag.episode_id == episode_id)
                            .order_by(EpisodeQualityFlag.flag)))
    return tx.get(EpisodeQuality, episode_id), flags


def episode_flags(tx: Transaction, episode_ids: Iterable[uuid.UUID]
                  ) -> dict[uuid.UUID, list[str]]:
    """Each episode's raised flags by name (episodes without flags are absent)."""
    ids = list(episode_ids)
    out: dict[uuid.UUID, list[str]] = {}
    if not ids:
        return out
    rows = tx.execute(select(EpisodeQualityFlag.episode_id, EpisodeQualityFlag.flag)
                      .where(EpisodeQualityFlag.episode_id.in_(ids))
                      .order_by(EpisodeQualityFlag.flag))
    for episode_id, flag in rows:
        out.setdefault(episode_id, []).append(flag)
    return out
