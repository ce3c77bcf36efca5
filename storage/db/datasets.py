"""Datasets: named, frozen selections of episodes for training and export."""

from __future__ import annotations

import uuid
from collections.abc import Iterable
from typing import Any

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.episodes import list_episodes
from storage.db.filters import EpisodeFilter
from storage.db.models import Dataset, DatasetEpisode, EpisodeRow
from storage.db.rows import as_uuid, fetch, insert, json_object, non_negative_int
from storage.db.vocabulary import validate_name
from storage.errors import InvalidValueError, NotFoundError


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


HASH_PREFIX_MIN = 6  # a dataset named by its hash: at least this many hex characters


def create_dataset_version(
    tx: Transaction,
    name: str,
    *,
    content_hash: str,
    task: str,
    robot: str,
    manifest: dict[str, Any],
    steps_by_source: dict[str, int],
    step_count: int,
    criteria: dict[str, Any],
    episode_ids: Iterable[uuid.UUID | str],
    description: str | None = None,
) -> Dataset:
    """A frozen dataset version (`storage.dataset_versions.freeze_dataset` builds its fields):
    the row with its hash, sizes and manifest, and its episodes as the dataset's membership."""
    members = [as_uuid(value, "episode id") for value in episode_ids]
    dataset = Dataset(
        name=validate_name(name, "dataset name"), description=description,
        filter=json_object(criteria, "criteria"), content_hash=content_hash, task=task,
        robot=robot, episode_count=len(members), step_count=non_negative_int(step_count,
                                                                              "step_count"),
        steps_by_source=json_object(steps_by_source, "steps_by_source"),
        manifest=json_object(manifest, "manifest"),
    )
    insert(tx, dataset, f"a dataset named {name!r} (or with hash {content_hash[:12]}) exists")
    add_episodes(tx, dataset.id, members)
    return dataset


def find_dataset_by_hash(tx: Transaction, content_hash: str) -> Dataset | None:
    """The dataset version with exactly this content hash, if one was frozen."""
    return tx.scalars(select(Dataset).where(Dataset.content_hash == content_hash)).one_or_none()


def resolve_dataset(tx: Transaction, reference: str) -> Dataset:
    """The dataset a user named: its name, its id, or a prefix of its content hash (at least
    `HASH_PREFIX_MIN` hex characters, matching one version)."""
    text = str(reference).strip()
    row = tx.scalars(select(Dataset).where(Dataset.name == text)).one_or_none()
    if row is not None:
        return row
    try:
        return fetch(tx, Dataset, uuid.UUID(text))
    except (ValueError, NotFoundError):
        pass
    prefix = text.lower()
    if len(prefix) >= HASH_PREFIX_MIN and all(c in "0123456789abcdef" for c in prefix):
        matches = list(tx.scalars(select(Dataset).where(
            Dataset.content_hash.startswith(prefix, autoescape=True)).limit(2)))
        if len(matches) == 1:
            return matches[0]
        if matches:
            raise InvalidValueError(f"dataset hash prefix {prefix!r} matches more than one "
                                    "version; give more characters")
    raise NotFoundError(f"no dataset named {text!r}, with that id, or whose hash starts with it "
                        f"(a hash prefix needs {HASH_PREFIX_MIN}+ hex characters); see "
                        "`tandem datasets list`")


def list_dataset_versions(tx: Transaction, *, task: str | None = None) -> list[Dataset]:
    """Frozen dataset versions (those with a content hash), newest first."""
    query = select(Dataset).where(Dataset.content_hash.is_not(None))
    if task is not None:
        query = query.where(Dataset.task == task)
    return list(tx.scalars(query.order_by(Dataset.created_at.desc(), Dataset.id.desc())))
