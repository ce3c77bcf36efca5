"""The id of a session's episode in its recording: ``<session id>-<index in session, 4 digits>``.

It names the episode's file (``<id>.mcap``), its ``EpisodeMeta.episode_id`` and the switcher's
train/held-out split; the database index has its own UUIDs and keeps this one in the recording
key. One place makes it and one parses it.
"""

from __future__ import annotations

from storage.recording.errors import InvalidRecordError


def episode_recording_id(session_id: str, index: int) -> str:
    """The recording id of episode ``index`` (0-based) of session ``session_id``."""
    if not session_id or isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise InvalidRecordError(f"no recording id for session {session_id!r}, index {index!r}")
    return f"{session_id}-{index:04d}"


def parse_episode_recording_id(recording_id: str) -> tuple[str, int]:
    """``(session id, index)`` of a recording id; :class:`InvalidRecordError` if it is not one."""
    session_id, _, index = recording_id.rpartition("-")
    if not session_id or not index.isdigit():
        raise InvalidRecordError(f"{recording_id!r} is not a <session id>-<index> recording id")
    return session_id, int(index)


__all__ = ["episode_recording_id", "parse_episode_recording_id"]
