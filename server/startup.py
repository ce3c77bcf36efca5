"""What the server does before it accepts connections: data dir, schema, crashed recordings.

1. Upgrade the database schema (idempotent).
2. Recover recordings a crash left as ``.partial`` files into valid MCAP files, and mark their
   episodes ``interrupted`` with the steps the file really holds. This runs before any worker
   starts: a ``.partial`` being written by a live recorder would look like a crashed one.
3. Mark whatever the previous server left running (episodes, sessions) ``interrupted``.

All of it blocks on I/O, so it runs in a thread.
"""

from __future__ import annotations

import asyncio
import logging

from sqlalchemy import select

from server.sessions.db_journal import DatabaseJournal, recording_key
from server.settings import TandemSettings
from storage.db import Database, mark_episode_interrupted, mark_unfinished_interrupted
from storage.db.migrate import upgrade_database
from storage.db.models import Episode
from storage.errors import StorageError
from storage.objectstore import open_object_store
from storage.recording import recover_interrupted

log = logging.getLogger(__name__)
RESTART_REASON = "server_restart"


def _prepare(settings: TandemSettings) -> DatabaseJournal:
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    settings.recordings_dir.mkdir(parents=True, exist_ok=True)
    assert settings.database_url is not None and settings.object_store_url is not None
    upgrade_database(settings.database_url)
    database = Database.open(settings.database_url)
    store = open_object_store(settings.object_store_url)
    recovered = recover_interrupted(settings.recordings_dir)
    with database.transaction() as tx:
        for recording in recovered:
            session_id = recording.path.parent.name
            key = recording_key(session_id, recording.path)
            episode = tx.scalars(select(Episode).where(Episode.recording_key == key)).first()
            log.warning("recovered interrupted recording %s (%d steps)", recording.path,
                        recording.steps_recovered)
            if episode is None:
                continue
            try:
                mark_episode_interrupted(tx, episode.id, step_count=recording.steps_recovered,
                                         reason=RESTART_REASON, recording_key=key)
            except StorageError:  # it had finished; the partial was a late copy
                pass
        left = mark_unfinished_interrupted(tx, reason=RESTART_REASON)
    if left.sessions or left.episodes:
        log.warning("marked %d sessions and %d episodes of the previous run interrupted",
                    len(left.sessions), len(left.episodes))
    return DatabaseJournal(database, store, settings.recordings_dir)


async def prepare_storage(settings: TandemSettings) -> DatabaseJournal:
    return await asyncio.to_thread(_prepare, settings)
