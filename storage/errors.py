"""The closed set of errors the storage package raises on purpose.

Callers catch :class:`StorageError` to handle every storage failure; the subclasses let them
tell bad input (400-style) from missing rows (404-style) and conflicts (409-style).
"""

from __future__ import annotations


class StorageError(Exception):
    """Root of every error raised on purpose by :mod:`storage`."""


class DatabaseConfigError(StorageError):
    """A database URL or data directory that Tandem cannot use."""


class MigrationError(StorageError):
    """The schema could not be upgraded, or the database is not at the expected revision."""


class InvalidValueError(StorageError, ValueError):
    """A field value outside its documented domain (an unknown status, a negative step...)."""


class InvalidFilterError(InvalidValueError):
    """A filter (``EpisodeFilter``, ``SessionFilter``) with a value it cannot use."""


class NotFoundError(StorageError, LookupError):
    """A row that was asked for by id or name does not exist."""


class ConflictError(StorageError):
    """The write would break a uniqueness rule (a dataset name taken, a duplicate version)."""


class InvalidStateError(StorageError):
    """The row is not in a state that allows this transition (finishing a finished episode)."""


class ObjectStoreError(StorageError):
    """An object store could not be opened or an operation on it failed."""


class InvalidObjectKeyError(ObjectStoreError, ValueError):
    """An object key that is not a clean relative path (``..``, a leading ``/``, empty parts)."""


class ObjectNotFoundError(ObjectStoreError, LookupError):
    """No object is stored under the key."""
