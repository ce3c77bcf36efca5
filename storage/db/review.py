"""Episode review: tags (free, and the reserved ``exclude``), a note, a failure reason, spans.

Reviewers are people with a key (the REST API passes the key's name as ``by``). A review
replaces what was there (`set_review`: the tags given are the episode's tags from then on), so
a client that shows the review and saves it back is idempotent; spans are added one by one
(`add_span`) and removed by id (`delete_span`). Selections read the tags through
`storage.db.filters.EpisodeFilter` (``tags``, ``excluded``, ``failure_reason``).
"""

from __future__ import annotations

import uuid
from collections.abc import Collection, Iterable
from dataclasses import dataclass
from datetime import datetime

from sqlalchemy import delete, select

from storage.db.database import Transaction
from storage.db.filters import TAG_PATTERN
from storage.db.models import EpisodeRow
from storage.db.review_models import (
    REASON_LENGTH,
    EpisodeReview,
    EpisodeSpan,
    EpisodeTag,
)
from storage.db.rows import as_uuid, fetch
from storage.db.types import utc_now
from storage.db.vocabulary import EpisodeStatus
from storage.errors import InvalidValueError, NotFoundError

MAX_TAGS = 32
MAX_NOTE_LENGTH = 10_000


@dataclass(frozen=True)
class Review:
    """An episode's review as it stands (no review yet: no tags, no note, no reason)."""

    episode_id: uuid.UUID
    tags: list[str]
    note: str | None
    failure_reason: str | None
    updated_by: str | None
    updated_at: datetime | None
    spans: list[EpisodeSpan]


def check_tags(tags: Collection[str]) -> list[str]:
    """The tags, in order, each once; refused unless each is a tag (`TAG_PATTERN`)."""
    if isinstance(tags, str) or not all(isinstance(tag, str) for tag in tags):
        raise InvalidValueError(f"tags must be a list of strings, got {tags!r}")
    unique = list(dict.fromkeys(tags))
    if len(unique) > MAX_TAGS:
        raise InvalidValueError(f"at most {MAX_TAGS} tags, got {len(unique)}")
    for tag in unique:
        if not TAG_PATTERN.fullmatch(tag):
            raise InvalidValueError(f"{tag!r} is not a tag: 1-64 characters of a-z, 0-9, "
                                    "'_.:-', starting with a letter or digit")
    return unique


def _text(value: str | None, field: str, limit: int) -> str | None:
    if value is None:
        return None
    if not isinstance(value, str) or "\x00" in value or len(value) > limit:
        raise InvalidValueError(f"{field} must be text of at most {limit} characters, no NUL")
    return value if value.strip() else None


def get_review(tx: Transaction, episode_id: uuid.UUID | str) -> Review:
    episode = fetch(tx, EpisodeRow, episode_id)
    row = tx.get(EpisodeReview, episode.id)
    tags = episode_tags(tx, [episode.id]).get(episode.id, [])
    spans = list(tx.scalars(select(EpisodeSpan).where(EpisodeSpan.episode_id == episode.id)
                            .order_by(EpisodeSpan.start_step, EpisodeSpan.id)))
    return Review(episode.id, tags, row.note if row else None,
                  row.failure_reason if row else None, row.updated_by if row else None,
                  row.updated_at if row else None, spans)


def set_review(tx: Transaction, episode_id: uuid.UUID | str, *, tags: Collection[str],
               note: str | None, failure_reason: str | None, by: str | None) -> Review:
    """Make the episode's tags exactly ``tags`` and its note and failure reason these (None or
    blank: none)."""
    episode = fetch(tx, EpisodeRow, episode_id)
    wanted = check_tags(tags)
    note = _text(note, "note", MAX_NOTE_LENGTH)
    reason = _text(failure_reason, "failure_reason", REASON_LENGTH)
    have = set(episode_tags(tx, [episode.id]).get(episode.id, []))
    gone = have - set(wanted)
    if gone:
        tx.execute(delete(EpisodeTag).where(EpisodeTag.episode_id == episode.id,
                                            EpisodeTag.tag.in_(gone)))
    for tag in wanted:
        if tag not in have:
            tx.add(EpisodeTag(episode_id=episode.id, tag=tag, created_by=by))
    row = tx.get(EpisodeReview, episode.id, with_for_update=True)
    if row is None:
        row = EpisodeReview(episode_id=episode.id)
        tx.add(row)
    row.note, row.failure_reason, row.updated_by, row.updated_at = note, reason, by, utc_now()
    tx.flush()
    return get_review(tx, episode.id)


def add_span(tx: Transaction, episode_id: uuid.UUID | str, *, start_step: int, end_step: int,
             label: str, note: str | None = None, by: str | None = None) -> EpisodeSpan:
    """Mark steps ``[start_step, end_step)`` of the episode; a finished episode's span must lie
    within its steps."""
    episode = fetch(tx, EpisodeRow, episode_id)
    for name, value in (("start_step", start_step), ("end_step", end_step)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise InvalidValueError(f"{name} must be a non-negative integer, got {value!r}")
    if end_step <= start_step:
        raise InvalidValueError(f"end_step ({end_step}) must be after start_step ({start_step})")
    if episode.status != EpisodeStatus.RUNNING and end_step > episode.step_count:
        raise InvalidValueError(f"end_step ({end_step}) is beyond the episode's "
                                f"{episode.step_count} steps")
    (label,) = check_tags([label])
    span = EpisodeSpan(episode_id=episode.id, start_step=start_step, end_step=end_step,
                       label=label, note=_text(note, "note", MAX_NOTE_LENGTH), created_by=by)
    tx.add(span)
    tx.flush()
    return span


def delete_span(tx: Transaction, episode_id: uuid.UUID | str, span_id: uuid.UUID | str) -> None:
    span = tx.get(EpisodeSpan, as_uuid(span_id, "span id"))
    if span is None or span.episode_id != as_uuid(episode_id, "episode id"):
        raise NotFoundError(f"no span {span_id} on episode {episode_id}")
    tx.delete(span)
    tx.flush()


def episode_tags(tx: Transaction, episode_ids: Iterable[uuid.UUID]) -> dict[uuid.UUID, list[str]]:
    """Each episode's tags, alphabetically (episodes without tags are absent)."""
    ids = list(episode_ids)
    out: dict[uuid.UUID, list[str]] = {}
    if not ids:
        return out
    rows = tx.execute(select(EpisodeTag.episode_id, EpisodeTag.tag)
                      .where(EpisodeTag.episode_id.in_(ids)).order_by(EpisodeTag.tag))
    for episode_id, tag in rows:
        out.setdefault(episode_id, []).append(tag)
    return out
