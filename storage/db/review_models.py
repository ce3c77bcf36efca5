"""The tables of episode review and automatic quality flags (migration 0008).

- ``episode_tags``: free tags a reviewer puts on an episode, and the reserved ``exclude``
  (`EXCLUDE_TAG`): an excluded episode is left out of every `EpisodeFilter` selection unless
  the filter asks for it (`storage.db.filters.Excluded`), so it never enters a dataset by default.
- ``episode_reviews``: an episode's note and the reviewer's failure reason (one row an episode).
- ``episode_spans``: step ranges ``[start_step, end_step)`` a reviewer marked, with a label.
- ``episode_quality``: what the server computed from the closed recording (statistics and the
  thresholds in force); ``episode_quality_flags``: one row per flag raised.

They live beside ``models.py`` so the shared tables' module stays as it is; repositories:
`storage.db.review`, `storage.db.quality`.
"""

from __future__ import annotations

import uuid
from datetime import datetime
from typing import Any

from sqlalchemy import CheckConstraint, Float, ForeignKey, Integer, String, Text
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base
from storage.db.ids import new_id
from storage.db.types import utc_now

TAG_LENGTH = 64
REASON_LENGTH = 128
EXCLUDE_TAG = "exclude"
"""The reserved tag that keeps an episode out of training selections."""


def _episode_key(primary: bool = True) -> Mapped[uuid.UUID]:
    return mapped_column(ForeignKey("episodes.id", ondelete="CASCADE"), primary_key=primary)


class EpisodeTag(Base):
    __tablename__ = "episode_tags"

    episode_id: Mapped[uuid.UUID] = _episode_key()
    tag: Mapped[str] = mapped_column(String(TAG_LENGTH), primary_key=True, index=True)
    created_by: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class EpisodeReview(Base):
    __tablename__ = "episode_reviews"

    episode_id: Mapped[uuid.UUID] = _episode_key()
    note: Mapped[str | None] = mapped_column(Text)
    failure_reason: Mapped[str | None] = mapped_column(String(REASON_LENGTH), index=True)
    updated_by: Mapped[str | None] = mapped_column(String(128))
    updated_at: Mapped[datetime] = mapped_column(default=utc_now)


class EpisodeSpan(Base):
    __tablename__ = "episode_spans"
    __table_args__ = (
        CheckConstraint("start_step >= 0", name="span_start_non_negative"),
        CheckConstraint("end_step > start_step", name="span_not_empty"),
    )

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    episode_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("episodes.id", ondelete="CASCADE"), index=True
    )
    start_step: Mapped[int] = mapped_column(Integer)
    end_step: Mapped[int] = mapped_column(Integer)
    label: Mapped[str] = mapped_column(String(TAG_LENGTH))
    note: Mapped[str | None] = mapped_column(Text)
    created_by: Mapped[str | None] = mapped_column(String(128))
    created_at: Mapped[datetime] = mapped_column(default=utc_now)


class EpisodeQuality(Base):
    __tablename__ = "episode_quality"

    episode_id: Mapped[uuid.UUID] = _episode_key()
    stats: Mapped[dict[str, Any]] = mapped_column(default=dict)
    thresholds: Mapped[dict[str, Any]] = mapped_column(default=dict)
    computed_at: Mapped[datetime] = mapped_column(default=utc_now)


class EpisodeQualityFlag(Base):
    """One flag raised on an episode: how often (``occurrences``: separate stretches), over how
    many steps, from which step first, and its worst value (seconds still, the largest jump,
    the longest gap in seconds, the slowest step in seconds)."""

    __tablename__ = "episode_quality_flags"

    episode_id: Mapped[uuid.UUID] = _episode_key()
    flag: Mapped[str] = mapped_column(String(32), primary_key=True, index=True)
    occurrences: Mapped[int] = mapped_column(Integer)
    steps: Mapped[int] = mapped_column(Integer)
    first_step: Mapped[int] = mapped_column(Integer)
    worst: Mapped[float] = mapped_column(Float)
