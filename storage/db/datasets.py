"""Datasets: named, frozen selections of episodes for training and export."""

from __future__ import annotations

import uuid
from collections.abc import Iterable

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.episodes import list_episodes
from storage.db.filters import EpisodeFilter
from storage.db.models import Dataset, DatasetEpisode, EpisodeRow
from storage.db.rows import as_uuid, fetch, insert
from storage.db.vocabulary import validate_name
from storage.errors import NotFoundError


def create_dataset(
    tx: Transaction,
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
    insert(tx, dataset, f"a dataset named {name!r} already exists")
    chosen: list[uuid.UUID] = []
    if episode_filter is not None:
        chosen.extend(episode.id for episode in list_episodes(tx, episode_filter))
    chosen.extend(as_uuid(value, "episode id") for value in episode_ids)
    add_episodes(tx, dataset.id, chosen)
    return dataset


def add_episodes(
    tx: Transaction, dataset_id: uuid.UUID | str, episode_ids: Iterable[uuid.UUID | str]
) -> int:
    """Add episodes to a dataset; ones already in it are skipped. Returns how many were added."""
    dataset = fetch(tx, Dataset, dataset_id)
    wanted = list(dict.fromkeys(as_uuid(value, "episode id") for value in episode_ids))
    if not wanted:
        return 0
    found = set(tx.scalars(select(EpisodeRow.id).where(EpisodeRow.id.in_(wanted))))
    missing = [str(value) for value in wanted if value not in found]
    if missing:
        raise NotFoundError(f"no episode(s) with id {', '.join(missing[:5])}")
    present = set(
        tx.scalars(
            select(DatasetEpisode.episode_id).where(
                DatasetEpisode.dataset_id == dataset.id, DatasetEpisode.episode_id.in_(wanted)
            )
        )
    )
    new = [value for value in wanted if value not in present]
    tx.add_all(DatasetEpisode(dataset_id=dataset.id, episode_id=value) for value in new)
    tx.flush()
    return len(new)


def get_dataset(tx: Transaction, dataset_id: uuid.UUID | str) -> Dataset:
    return fetch(tx, Dataset, dataset_id)


def get_dataset_by_name(tx: Transaction, name: str) -> Dataset:
    row = tx.scalars(select(Dataset).where(Dataset.name == name)).one_or_none()
    if row is None:
        raise NotFoundError(f"no dataset named {name!r}")
    return row


def list_datasets(tx: Transaction) -> list[Dataset]:
    return list(tx.scalars(select(Dataset).order_by(Dataset.created_at, Dataset.id)))


def dataset_episode_ids(tx: Transaction, dataset_id: uuid.UUID | str) -> list[uuid.UUID]:
    """The ids of the dataset's episodes in recording order (see also EpisodeFilter.dataset_id)."""
    dataset = fetch(tx, Dataset, dataset_id)
    query = (
        select(EpisodeRow.id)
        .join(DatasetEpisode, DatasetEpisode.episode_id == EpisodeRow.id)
        .where(DatasetEpisode.dataset_id == dataset.id)
        .order_by(EpisodeRow.started_at, EpisodeRow.id)
    )
    return list(tx.scalars(query))
