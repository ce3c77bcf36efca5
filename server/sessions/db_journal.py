"""The durable journal: sessions, episodes, control segments and events in the storage database.

Every call from the event loop only enqueues a closure; ONE writer thread runs them in order,
each in its own transaction, so the index is written in the order things happened and the event
loop never waits for the database. A failed write is logged and the next one goes on: the
recordings (written by the workers) are the primary data, the index can be rebuilt from them.

Every recording, once finished (closed by its worker, or recovered after the worker died), is
the truth the index is rebuilt from (:mod:`server.sessions.reconcile`): the live rows written
from events are a running summary, the reconciled ones what the file holds.

Finished recordings are published to the object store under ``recordings/<session>/<file>``.
With the default local store rooted at the data directory that key IS the file the worker wrote,
so nothing is copied; with S3 the file is uploaded.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import queue
import threading
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, TypeVar

from protocol import ControlSource
from server.arbiter import Signal
from server.sessions.reconcile import reconcile_file, reconcile_session, recording_key
from server.worker.events import (
    ControlChanged,
    EpisodeStarted,
    PartSources,
    PolicyVersions,
    RecordingClosed,
    SessionEvent,
)
from storage.db import (
    Database,
    append_control_segment,
    append_event,
    create_episode,
    create_session,
    driving_version_id,
    ensure_operator,
    finish_episode,
    mark_episode_interrupted,
)
from storage.db.quality import Flag, save_quality
from storage.db.sessions import set_session_status
from storage.errors import StorageError
from storage.objectstore import LocalObjectStore, ObjectStore
from storage.recording import RecordingError
from storage.recording.ids import episode_recording_id
from storage.recording.quality import QualityThresholds, assess_recording

if TYPE_CHECKING:
    from sqlalchemy.orm import Session

    from server.api.schemas import SessionCreate
    from server.sessions.session import EpisodeInfo, LiveSession

log = logging.getLogger(__name__)
T = TypeVar("T")

# server.api.schemas.SessionStatus -> storage.db.vocabulary.SessionStatus
_DB_STATUS = {"starting": None, "ready": None, "running": "running", "paused": "paused",
              "ended": "ended", "failed": "failed"}
# A worker's control event fields that the control segment itself stores ("previous" is the
# segment before it; the part sources are the segment's own columns); the rest are details of
# the change.
CONTROL_CORE_FIELDS = frozenset({"source", "trigger", "previous", "sim_time", "arm_source",
                                 "hand_source"})


def _driving_version(tx: Session, source: ControlSource, parts: PartSources,
                     policies: PolicyVersions | None) -> uuid.UUID | None:
    """The registered version of the policy that drives a segment (the whole robot or a part
    of it), so the index says which version drove each segment (a correction's is the segment
    before it); reconciling from the recording keeps it (`storage.reconcile`)."""
    if policies is None:
        return None
    return driving_version_id(tx, policies.policy_version, source.value, parts.arm.value,
                              parts.hand.value)


@dataclass
class _EpisodeRow:
    id: uuid.UUID
    running: bool = True


@dataclass
class _SessionRows:
    episodes: dict[int, _EpisodeRow] = field(default_factory=dict)


class DatabaseJournal:
    def __init__(self, database: Database, store: ObjectStore | None, recordings_dir: Path,
                 *, quality: QualityThresholds | None = None) -> None:
        self.db = database
        self.store = store
        self.recordings_dir = recordings_dir
        self.quality = quality or QualityThresholds()
        self.server_id: str | None = None
        """The server whose sessions these are (set at start-up, `server.cluster.identity`)."""
        self._rows: dict[str, _SessionRows] = {}
        self._queue: queue.Queue[Callable[[], None] | None] = queue.Queue()
        self.failed_writes = 0
        self._thread = threading.Thread(target=self._run, name="tandem-journal", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ the writer thread

    def _run(self) -> None:
        while (job := self._queue.get()) is not None:
            try:
                job()
            except Exception:  # one bad write must not stop the journal
                self.failed_writes += 1
                log.exception("journal write failed")

    def _submit(self, work: Callable[[Session], T]) -> concurrent.futures.Future[T]:
        future: concurrent.futures.Future[T] = concurrent.futures.Future()

        def job() -> None:
            try:
                with self.db.transaction() as tx:
                    result = work(tx)
            except BaseException as exc:
                future.set_exception(exc)
                raise
            future.set_result(result)

        self._queue.put(job)
        return future

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(30.0)
        self.db.close()

    # ------------------------------------------------------------------ Journal

    async def register(self, request: SessionCreate) -> str:
        """Create the session row; its id becomes the session id everywhere."""
        def create(tx: Session) -> str:
            operator_id = None
            if request.operator is not None:
                operator_id = ensure_operator(tx, request.operator).id
            row = create_session(tx, task=request.task, robot=request.robot, mode=request.mode,
                                 operator_id=operator_id, seed=request.seed,
                                 server_id=self.server_id)
            return str(row.id)

        session_id = await asyncio.wrap_future(self._submit(create))
        self._rows[session_id] = _SessionRows()
        return session_id

    def session_created(self, session: LiveSession) -> None:
        pass  # the row exists since `register`

    def session_status(self, session: LiveSession) -> None:
        status = _DB_STATUS[session.status.value]
        if status is not None:
            reason = session.failure
            self._submit(lambda tx: set_session_status(tx, session.id, status, reason=reason))

    def session_failed(self, session: LiveSession, reason: str) -> None:
        """The worker died: recover its unfinished recordings, rebuild their episodes from them.

        The server's own ``interrupted`` (queued just before, with the steps it knew) is
        overwritten by what the recovered file holds; the index's reason stays the server's.
        """
        rows = self._rows.get(session.id)
        directory = self.recordings_dir / session.id

        def recover(tx: Session) -> None:
            from storage.recording import recover_interrupted

            for recovered in recover_interrupted(directory):
                self.publish(session.id, recovered.path)
                log.warning("session %s: recovered %s (%d steps)", session.id, recovered.path,
                            recovered.steps_recovered)
            reconcile_session(tx, session.id, self.recordings_dir, crash_reason=reason[:200])
            if rows is not None:
                for row in rows.episodes.values():
                    row.running = False

        self._submit(recover)

    def episode_started(self, session: LiveSession, episode: EpisodeInfo) -> None:
        rows = self._rows.setdefault(session.id, _SessionRows())
        control_hz = session.control_hz
        name = f"{episode_recording_id(session.id, episode.index)}.mcap"
        key = recording_key(session.id, Path(name))

        link = episode.rewound_from

        def start(tx: Session) -> None:
            # A rewind's branch: the branch it continues was indexed before it (one writer).
            branch = rows.episodes.get(link.episode) if link is not None else None
            rewound_from = ((branch.id, link.step)
                            if branch is not None and link is not None else None)
            row = create_episode(tx, session.id, seed=episode.seed, control_hz=control_hz,
                                 reset_options=episode.reset_options, recording_key=key,
                                 extra={"index": episode.index}, rewound_from=rewound_from)
            rows.episodes[episode.index] = _EpisodeRow(row.id)

        self._submit(start)

    def episode_ended(self, session: LiveSession, episode: EpisodeInfo) -> None:
        rows = self._rows.get(session.id)
        if rows is None:
            return
        status, steps, reason, sim_time = (episode.status, episode.steps, episode.reason,
                                           episode.sim_time)

        def end(tx: Session) -> None:
            row = rows.episodes.get(episode.index)
            if row is None or not row.running:
                return
            if status == "interrupted":
                mark_episode_interrupted(tx, row.id, step_count=steps, reason=reason)
            else:
                finish_episode(tx, row.id, status=status, step_count=steps,
                               sim_duration_s=sim_time,
                               failure_reason=reason if status != "succeeded" else None)
            row.running = False

        self._submit(end)

    def event(self, session: LiveSession, event: SessionEvent) -> None:
        rows = self._rows.get(session.id)
        if rows is None:
            return
        payload = event.payload()  # now: the writer thread runs it later

        def record(tx: Session) -> None:
            row = rows.episodes.get(event.episode) if event.episode is not None else None
            if isinstance(event, EpisodeStarted) and row is not None:
                control = event.control
                parts = control.part_sources
                append_control_segment(tx, row.id, source=control.source.value,
                                       trigger=control.trigger, start_step=0,
                                       start_sim_time=control.sim_time,
                                       arm_source=parts.arm.value, hand_source=parts.hand.value,
                                       policy_version_id=_driving_version(
                                           tx, control.source, parts, event.policies))
            if isinstance(event, ControlChanged):
                if row is not None and row.running and event.signal != Signal.EPISODE_OVER:
                    # The rest of the change (arbiter state, versions, switch threshold) goes
                    # in the event's payload, so the index holds what the recording holds.
                    details = {k: v for k, v in payload.items() if k not in CONTROL_CORE_FIELDS}
                    parts = event.part_sources
                    append_control_segment(tx, row.id, source=event.source.value,
                                           trigger=event.trigger, start_step=event.step or 0,
                                           start_sim_time=event.sim_time, details=details,
                                           arm_source=parts.arm.value,
                                           hand_source=parts.hand.value,
                                           policy_version_id=_driving_version(
                                               tx, event.source, parts, event.policies))
                return
            if isinstance(event, RecordingClosed) and event.totals is not None:
                path = Path(event.totals.path)
                if row is not None:  # the file is the truth: the index follows it
                    reconcile_file(tx, row.id, path)
                    self.assess(row.id, path)
                self.publish(session.id, path)
            append_event(tx, kind=event.kind, session_id=session.id,
                         episode_id=row.id if row is not None else None, step=event.step,
                         payload=payload)

        self._submit(record)

    # ------------------------------------------------------------------ quality flags

    def assess(self, episode_id: uuid.UUID, path: Path) -> threading.Thread:
        """Compute the closed recording's quality flags beside the writer (reading a whole
        episode takes a while: the journal's other writes must not wait), then store them."""

        def run() -> None:
            try:
                report = assess_recording(path, self.quality)
            except (RecordingError, OSError, ValueError):
                log.exception("cannot assess the quality of %s", path)
                return
            flags = [Flag(f.flag, f.occurrences, f.steps, f.first_step, f.worst)
                     for f in report.flags]
            self._submit(lambda tx: save_quality(tx, episode_id, flags=flags,
                                                 stats=report.stats,
                                                 thresholds=self.quality.to_dict()))

        thread = threading.Thread(target=run, name="tandem-quality", daemon=True)
        thread.start()
        return thread

    # ------------------------------------------------------------------ object store

    def publish(self, session_id: str, path: Path) -> str | None:
        """Put a finished recording in the object store (a no-op for the local default)."""
        key = recording_key(session_id, path)
        if self.store is None or not path.exists():
            return key
        if isinstance(self.store, LocalObjectStore) and self.store.path(key) == path.resolve():
            return key  # the spool file is already the object
        try:
            self.store.put_file(key, path)
        except (StorageError, OSError):
            log.exception("could not publish %s to the object store", path)
        return key
