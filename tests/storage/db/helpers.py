"""Small builders shared by the database tests (real rows through the real repositories)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

from sqlalchemy.orm import Session

from storage.db import CollectionSession, EpisodeRow, create_episode, create_session

T0 = datetime(2025, 3, 1, 12, 0, tzinfo=UTC)


def at(seconds: float) -> datetime:
    """A fixed instant ``seconds`` after T0 (tests never depend on the wall clock)."""
    return T0 + timedelta(seconds=seconds)


def new_session(tx: Session, **overrides: object) -> CollectionSession:
    fields: dict[str, object] = {"task": "pick_place", "robot": "xarm7_ability", "mode": "teleop"}
    fields.update(overrides)
    return create_session(tx, **fields)  # type: ignore[arg-type]


def new_episode(tx: Session, session: CollectionSession, **overrides: object) -> EpisodeRow:
    return create_episode(tx, session.id, **overrides)  # type: ignore[arg-type]
