"""What the server does before it accepts connections: data dir, schema, crashed recordings.

1. Upgrade the database schema (idempotent).
2. Recover recordings a crash left as ``.partial`` files into valid MCAP files. This runs
   before any worker starts: a ``.partial`` being written by a live recorder would look like a
   crashed one.
3. Rebuild, from their recordings, the episodes of every session the previous run left live,
   and of every recovered recording (:mod:`server.sessions.reconcile`): the index then holds
   exactly the steps, control segments and outcome the files hold. A worker that outlived its
   server closed its file ``interrupted`` (reason ``server_gone``); a file recovered from a
   ``.partial`` is ``interrupted`` too, with the reason ``server_restart``.
4. Mark whatever is still running (episodes without a recording, sessions) ``interrupted``.

Steps 3 and 4 touch only this server's sessions (`server.cluster.identity.server_id`): other
servers sharing the database run theirs. Then the server takes its lease (`server.cluster`).

All of it blocks on I/O, so it runs in a thread.
"""

from __future__ import annotations

import asyncio
import logging

from sqlalchemy import make_url, select
from sqlalchemy.exc import SQLAlchemyError

from server.auth.errors import StartupRefused
from server.cluster.identity import public_url, server_id
from server.cluster.lease import SERVER_LOST
from server.sessions.db_journal import DatabaseJournal
from server.sessions.reconcile import reconcile_session
from server.settings import TandemSettings
from storage.db import Database, mark_unfinished_interrupted, register_server
from storage.db.migrate import upgrade_database
from storage.db.models import CollectionSession
from storage.db.vocabulary import FINAL_SESSION_STATUSES
from storage.errors import StorageError
from storage.objectstore import ObjectStore, open_object_store
from storage.recording import recover_interrupted

log = logging.getLogger(__name__)
RESTART_REASON = "server_restart"
PROBE_PREFIX = "probes"
"""Where start-up writes (and deletes) its object-store probe."""


def _prepare(settings: TandemSettings) -> DatabaseJournal:
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    settings.recordings_dir.mkdir(parents=True, exist_ok=True)
    assert settings.database_url is not None and settings.object_store_url is not None
    shown = make_url(settings.database_url).render_as_string(hide_password=True)
    try:
        upgrade_database(settings.database_url)
    except (StorageError, SQLAlchemyError) as exc:
        raise StartupRefused(f"cannot use the database {shown}: {_first_line(exc)}. Check "
                             "TANDEM_DATABASE_URL and that the database is up") from None
    database = Database.open(settings.database_url)
    me = server_id(settings)
    try:
        store = open_object_store(settings.object_store_url)
        _probe(store, me)
    except (StorageError, OSError) as exc:
        raise StartupRefused(f"cannot write the object store {settings.object_store_url}: "
                             f"{_first_line(exc)}. Check TANDEM_OBJECT_STORE_URL (and, for S3, "
                             "its credentials and endpoint)") from None
    journal = DatabaseJournal(database, store, settings.recordings_dir,
                              quality=settings.quality.to_thresholds())
    recovered = recover_interrupted(settings.recordings_dir)
    for recording in recovered:
        log.warning("recovered interrupted recording %s (%d steps)", recording.path,
                    recording.steps_recovered)
    journal.server_id = me
    # Only this server's sessions (and unowned ones, from before servers were recorded): other
    # servers sharing the database run theirs. Those the others reaped while this one was
    # away are rebuilt too: their recordings are on this server's disk.
    mine = (CollectionSession.server_id == me) | CollectionSession.server_id.is_(None)
    with database.transaction() as tx:
        live = tx.scalars(select(CollectionSession.id).where(mine, (
            CollectionSession.status.not_in(FINAL_SESSION_STATUSES)
            | (CollectionSession.end_reason == SERVER_LOST))))
        sessions = {str(session_id) for session_id in live}
        sessions |= {recording.path.parent.name for recording in recovered}
        rebuilt = []
        for session_id in sorted(sessions):
            rebuilt += reconcile_session(tx, session_id, settings.recordings_dir,
                                         crash_reason=RESTART_REASON, adopt_orphans=True)
        left = mark_unfinished_interrupted(tx, reason=RESTART_REASON, servers=(me, None))
        register_server(tx, me, public_url=public_url(settings), lease_s=settings.lease_s)
    for path in rebuilt:  # e.g. to S3: the previous run died before it could upload them
        journal.publish(path.parent.name, path)
    if rebuilt:
        log.warning("rebuilt %d episodes of the previous run from their recordings",
                    len(rebuilt))
    if left.sessions or left.episodes:
        log.warning("marked %d sessions and %d episodes of the previous run interrupted",
                    len(left.sessions), len(left.episodes))
    return journal


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0]


def _probe(store: ObjectStore, me: str) -> None:
    """Write, read back and delete a small object: a store this server cannot write would
    otherwise be found out only when the first recording fails to publish."""
    key = f"{PROBE_PREFIX}/{me}"
    store.put_bytes(key, b"tandem start-up probe")
    if store.get(key) != b"tandem start-up probe":
        raise StorageError(f"{key} read back different bytes")
    store.delete(key)


async def prepare_storage(settings: TandemSettings) -> DatabaseJournal:
    return await asyncio.to_thread(_prepare, settings)
