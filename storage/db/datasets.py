"""Datasets: named, frozen selections of episodes for training and export."""

from __future__ import annotations

import uuid
from collections.abc import Iterable

from sqlalchemy import select
from sqlalchemy.orm import Session

from storage.db.episodes import list_episodes
from storage.db.filters import EpisodeFilter
from storage.db.models import Dataset, DatasetEpisode, Episode
from storage.db.rows import as_uuid, fetch, insert
from storage.db.vocabulary import validate_name
from storage.errors import NotFoundError


def create_dataset(
    db: Session,
    name: str,
    *,
    episode_filter: EpisodeFilter | None = None,
    episode_ids: Iterable[uuid.UUID | str] = (),
    description: str | None = None,
) -> Dataset:
    """A dataset of the episodes ``episode_filter`` selects now, plus ``episode_ids``.

    Membership is frozen at creation: episodes recorded later do not join it, so a training
    run can be reproduced. The filter is stored (as ``Dataset.filter``) to say how it was built.
    """
    dataset = Dataset(
        name=validate_name(name, "dataset name"),
        description=description,
        filter=None if episode_filter is None else episode_filter.to_dict(),
    )
    insert(db, dataset, f"a dataset named {name!r} already exists")
    chosen: list[uuid.UUID] = []
    if episode_filter is not None:
        chosen.extend(episode.id for episode in list_episodes(db, episode_filter))
    chosen.extend(as_uuid(value, "episode id") for value in episode_ids)
    add_episodes(db, dataset.id, chosen)
    return dataset


def add_episodes(
    db: Session, dataset_id: uuid.UUID | str, episode_ids: Iterable[uuid.UUID | str]
) -> int:
    """Add episodes to a dataset; ones already in it are skipped. Returns how many were added."""
    dataset = fetch(db, Dataset, dataset_id)
    wanted = list(dict.fromkeys(as_uuid(value, "episode id") for value in episode_ids))
    if not wanted:
        return 0
    found = set(db.scalars(select(Episode.id).where(Episode.id.in_(wanted))))
    missing = [str(value) for value in wanted if value not in found]
    if missing:
        raise NotFoundError(f"no episode(s) with id {', '.join(missing[:5])}")
    present = set(
        db.scalars(
            select(DatasetEpisode.episode_id).where(
                DatasetEpisode.dataset_id == dataset.id, DatasetEpisode.episode_id.in_(wanted)
            )
        )
    )
    new = [value for value in wanted if value not in present]
    db.add_all(DatasetEpisode(dataset_id=dataset.id, episode_id=value) for value in new)
    db.flush()
    return len(new)


def get_dataset(db: Session, dataset_id: uuid.UUID | str) -> Dataset:
    return fetch(db, Dataset, dataset_id)


def get_dataset_by_name(db: Session, name: str) -> Dataset:
    row = db.scalars(select(Dataset).where(Dataset.name == name)).one_or_none()
    if row is None:
        raise NotFoundError(f"no dataset named {name!r}")
    return row


def list_datasets(db: Session) -> list[Dataset]:
    return list(db.scalars(select(Dataset).order_by(Dataset.created_at, Dataset.id)))


def dataset_episode_ids(db: Session, dataset_id: uuid.UUID | str) -> list[uuid.UUID]:
    """The ids of the dataset's episodes in recording order (see also EpisodeFilter.dataset_id)."""
    dataset = fetch(db, Dataset, dataset_id)
    query = (
        select(Episode.id)
        .join(DatasetEpisode, DatasetEpisode.episode_id == Episode.id)
        .where(DatasetEpisode.dataset_id == dataset.id)
        .order_by(Episode.started_at, Episode.id)
    )
    return list(db.scalars(query))
