"""Choosing the recordings of an export from the index, with the REST API's episode filters.

The index (``storage.db``) says which episodes match an :class:`EpisodeFilter`; the object store
holds their recordings under ``EpisodeRow.recording_key``. Recordings are copied into a working
directory so that every exporter reads local files, whichever store they live in.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

from protocol.vocabulary import EpisodeStatus
from storage.db import Database, EpisodeFilter, get_episode, list_episodes
from storage.db.models import EpisodeRow
from storage.export.errors import ExportError
from storage.objectstore import ObjectStore


@dataclass(frozen=True)
class SelectedEpisode:
    """One matching episode and the local copy of its recording."""

    episode_id: str
    status: str
    recording_key: str
    path: Path


@dataclass(frozen=True)
class Selection:
    """Matching episodes with a recording, and those that have none (yet)."""

    episodes: list[SelectedEpisode]
    without_recording: list[str]

    @property
    def paths(self) -> list[Path]:
        return [episode.path for episode in self.episodes]


def _fetch(store: ObjectStore, row: EpisodeRow, workdir: Path) -> SelectedEpisode:
    assert row.recording_key is not None
    if not store.exists(row.recording_key):
        raise ExportError(f"episode {row.id}: recording {row.recording_key} is not in the store")
    # One file per episode id: two sessions may reuse a file name.
    local = store.get_file(row.recording_key, workdir / f"{row.id}.mcap")
    return SelectedEpisode(episode_id=str(row.id), status=str(row.status),
                           recording_key=row.recording_key, path=local)


def select_recordings(database: Database, store: ObjectStore, criteria: EpisodeFilter,
                      workdir: Path) -> Selection:
    """The episodes ``criteria`` selects (in its order), their recordings copied to ``workdir``.

    Running episodes are skipped: their recordings are not finished.
    """
    with database.read() as tx:
        rows = list_episodes(tx, criteria)
    workdir.mkdir(parents=True, exist_ok=True)
    episodes: list[SelectedEpisode] = []
    missing: list[str] = []
    for row in rows:
        if row.status == EpisodeStatus.RUNNING:
            continue
        if row.recording_key is None:
            missing.append(str(row.id))
            continue
        episodes.append(_fetch(store, row, workdir))
    return Selection(episodes=episodes, without_recording=missing)


def fetch_recording(database: Database, store: ObjectStore, episode_id: str | uuid.UUID,
                    workdir: Path) -> SelectedEpisode:
    """The recording of one episode, copied to ``workdir``."""
    with database.read() as tx:
        row = get_episode(tx, episode_id)
    if row.recording_key is None:
        raise ExportError(f"episode {row.id} ({row.status}) has no recording")
    workdir.mkdir(parents=True, exist_ok=True)
    return _fetch(store, row, workdir)
