import uuid

import pytest
from sqlalchemy.orm import Session

from storage.db import (
    CollectionSession,
    ControlSource,
    Database,
    EpisodeFilter,
    EpisodeRow,
    add_episodes,
    append_control_segment,
    create_dataset,
    dataset_episode_ids,
    finish_episode,
    get_dataset,
    get_dataset_by_name,
    list_datasets,
    list_episodes,
)
from storage.errors import ConflictError, NotFoundError
from tests.storage.db.helpers import at, new_episode, new_session


def _episode(
    tx: Session, session: CollectionSession, start: float, source: str, status: str = "succeeded"
) -> EpisodeRow:
    episode = new_episode(tx, session, started_at=at(start))
    append_control_segment(tx, episode.id, source=source, trigger="manual", start_step=0)
    finish_episode(tx, episode.id, status=status, step_count=10, ended_at=at(start + 1))
    return episode


def test_a_dataset_freezes_what_its_filter_selects(database: Database) -> None:
    corrections = EpisodeFilter(control_source=ControlSource.HUMAN_CORRECTION, limit=None)
    with database.transaction() as tx:
        session = new_session(tx)
        first = _episode(tx, session, 0, "human:correction")
        _episode(tx, session, 1, "human")
        third = _episode(tx, session, 2, "human:correction", status="failed")
        dataset = create_dataset(
            tx, "corrections-r1", episode_filter=corrections, description="round 1"
        )
    with database.transaction() as tx:
        _episode(tx, session, 3, "human:correction")  # recorded after the dataset was built
    with database.read() as tx:
        assert dataset_episode_ids(tx, dataset.id) == [first.id, third.id]
        members = list_episodes(tx, EpisodeFilter(dataset_id=dataset.id, sort="started_at"))
        assert [e.id for e in members] == [first.id, third.id]
        stored = get_dataset_by_name(tx, "corrections-r1")
        assert EpisodeFilter.from_mapping(stored.filter or {}) == corrections
        assert stored.description == "round 1"


def test_episodes_can_be_added_by_id_without_duplicates(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx)
        a, b = _episode(tx, session, 0, "human"), _episode(tx, session, 1, "policy:task")
        dataset = create_dataset(tx, "hand-picked", episode_ids=[a.id])
        assert add_episodes(tx, dataset.id, [a.id, b.id, b.id]) == 1
        assert add_episodes(tx, dataset.id, []) == 0
        with pytest.raises(NotFoundError, match="no episode"):
            add_episodes(tx, dataset.id, [uuid.uuid4()])
    with database.read() as tx:
        assert dataset_episode_ids(tx, dataset.id) == [a.id, b.id]
        assert get_dataset(tx, dataset.id).filter is None
        assert [d.name for d in list_datasets(tx)] == ["hand-picked"]


def test_dataset_names_are_unique(database: Database) -> None:
    with database.transaction() as tx:
        create_dataset(tx, "all")
        with pytest.raises(ConflictError, match="all"):
            create_dataset(tx, "all")
        with pytest.raises(NotFoundError):
            get_dataset_by_name(tx, "none")
