"""Errors raised on purpose by :mod:`storage.recording` (all derive from ``StorageError``)."""

from __future__ import annotations

from storage.errors import StorageError


class RecordingError(StorageError):
    """Root of every recording failure."""


class InvalidRecordError(RecordingError, ValueError):
    """A ``StepRecord``, ``EpisodeMeta`` or event that breaks its documented contract."""


class RecorderClosedError(RecordingError):
    """``write``/``event``/``close`` on a recorder that is already closed."""


class RecorderFailedError(RecordingError):
    """The background writer died (disk full, I/O error); the cause is chained."""


class RecordingFormatError(RecordingError):
    """A file that is not a readable Tandem recording (not MCAP, wrong profile, unfinished)."""
