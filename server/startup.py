"""What the server does before it accepts connections: data dir, schema, crashed recordings.

Both the database upgrade and the recording recovery block on I/O, so they run in a thread.
Recovery runs before any worker starts, because a ``.partial`` file being written by a live
recorder would look like a crashed one.
"""

from __future__ import annotations

import asyncio
import logging

from server.sessions.journal import Journal, MemoryJournal
from server.settings import TandemSettings

log = logging.getLogger(__name__)


def _prepare(settings: TandemSettings) -> Journal:
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    settings.recordings_dir.mkdir(parents=True, exist_ok=True)
    from storage.recording import recover_interrupted

    for recovered in recover_interrupted(settings.recordings_dir):
        log.warning("recovered interrupted recording %s (%d steps)", recovered.path,
                    recovered.steps_recovered)
    return MemoryJournal()


async def prepare_storage(settings: TandemSettings) -> Journal:
    return await asyncio.to_thread(_prepare, settings)
