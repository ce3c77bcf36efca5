"""Bring a session's episodes in the index in line with their recordings (see storage.reconcile).

Used in three places: when a worker reports a recording closed, when a worker dies (its
unfinished recordings are recovered first), and on server start for whatever the previous run
left behind. Recordings live at ``<recordings_dir>/<session>/<session>-<index>.mcap``; their
object-store key is ``recordings/<session>/<file>`` (:func:`recording_key`).
"""

from __future__ import annotations

import logging
import uuid
from pathlib import Path

from sqlalchemy import select
from sqlalchemy.orm import Session

from protocol.vocabulary import EpisodeOutcome
from storage.db import create_episode
from storage.db.models import EpisodeRow
from storage.db.rows import as_uuid
from storage.db.types import utc_from_ns
from storage.errors import StorageError
from storage.reconcile import RECONCILED_KEY, reconcile_episode
from storage.recording import RecordingError, read_meta
from storage.recording.provenance import RecordedProvenance, read_provenance

log = logging.getLogger(__name__)


def recording_key(session_id: str, path: Path) -> str:
    return f"recordings/{session_id}/{path.name}"


def recording_path(recordings_dir: Path, key: str) -> Path:
    """Where the worker wrote the recording stored under ``key``."""
    _, session_id, name = key.split("/", 2)
    return recordings_dir / session_id / name


def reconcile_file(tx: Session, episode_id: object, path: Path, *,
                   crash_reason: str | None = None) -> RecordedProvenance | None:
    """Rebuild one episode's rows from ``path``; None (logged) if the file cannot be read.

    ``crash_reason`` is the index's reason for a file recovery closed ``interrupted`` (the server
    knows why, e.g. the worker's exit code; the file only that its recorder died).
    """
    try:
        recorded = read_provenance(path)
    except RecordingError as exc:
        log.error("cannot reconcile episode %s with %s: %s", episode_id, path, exc)
        return None
    # A recovered file's own reason only says that its recorder died; a worker that closed
    # its file itself (e.g. ``server_gone``) knew better than the caller.
    unclosed = recorded.recovered and recorded.outcome in (None, EpisodeOutcome.INTERRUPTED)
    reason = crash_reason if unclosed else None
    try:
        reconcile_episode(tx, episode_id, recorded,  # type: ignore[arg-type]
                          failure_reason=reason, recording_key=recording_key(
                              path.parent.name, path))
    except StorageError as exc:
        log.error("cannot reconcile episode %s with %s: %s", episode_id, path, exc)
        return None
    return recorded


def reconcile_session(tx: Session, session_id: str, recordings_dir: Path, *,
                      crash_reason: str | None = None, adopt_orphans: bool = False
                      ) -> list[Path]:
    """Reconcile the session's episodes whose recordings are finished; the files it used.

    Episodes already rebuilt from their closed file are skipped. ``adopt_orphans`` (on server
    start) also indexes a recording the index never heard of: the server can die between a
    worker opening an episode's file and the journal writing the episode's row.
    """
    episodes = list(tx.scalars(
        select(EpisodeRow).where(EpisodeRow.session_id == as_uuid(session_id, "session_id"))
        .order_by(EpisodeRow.index_in_session)))
    rows = [(episode.id, episode.recording_key) for episode in episodes
            if episode.recording_key is not None and RECONCILED_KEY not in (episode.extra or {})]
    if adopt_orphans:
        known = {episode.recording_key for episode in episodes}
        directory = recordings_dir / session_id
        for path in sorted(directory.glob("*.mcap")) if directory.is_dir() else []:
            key = recording_key(session_id, path)
            if key not in known and (adopted := _adopt(tx, session_id, path, key)) is not None:
                rows.append((adopted, key))
    used: list[Path] = []
    for episode_id, key in rows:
        path = recording_path(recordings_dir, key)
        if not path.is_file():
            continue  # never opened (e.g. recording off), or still a .partial: recover first
        if reconcile_file(tx, episode_id, path, crash_reason=crash_reason) is not None:
            used.append(path)
    return used


def _adopt(tx: Session, session_id: str, path: Path, key: str) -> uuid.UUID | None:
    """An episode row for a recording that has none, from the recording's metadata."""
    try:
        meta = read_meta(path)
        row = create_episode(
            tx, session_id, seed=meta.seed, reset_options=meta.reset_options,
            control_hz=meta.control_hz, recording_key=key,
            started_at=utc_from_ns(meta.started_at_ns),
            extra={"index": meta.extra.get("episode_index")},
            rewound_from=_rewound_from(tx, session_id, meta.extra.get("rewound_from")))
    except (RecordingError, StorageError) as exc:
        log.error("cannot index the orphan recording %s: %s", path, exc)
        return None
    log.warning("indexed %s, a recording the previous run never indexed", path)
    return row.id


def _rewound_from(tx: Session, session_id: str, link: object) -> tuple[uuid.UUID, int] | None:
    """A rewound branch's link (its recording's ``extra.rewound_from``) to the indexed episode
    it continues, found by that episode's recording; None if it is not indexed either."""
    if not isinstance(link, dict) or not isinstance(link.get("episode_id"), str) \
            or not isinstance(link.get("step"), int):
        return None
    key = recording_key(session_id, Path(f"{link['episode_id']}.mcap"))
    branch = tx.scalar(select(EpisodeRow.id).where(
        EpisodeRow.session_id == as_uuid(session_id, "session_id"),
        EpisodeRow.recording_key == key))
    return (branch, link["step"]) if branch is not None else None


__all__ = ["reconcile_file", "reconcile_session", "recording_key", "recording_path"]
