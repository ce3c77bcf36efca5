"""Errors raised on purpose by :mod:`storage.export` (all derive from ``StorageError``)."""

from __future__ import annotations

from storage.errors import StorageError


class ExportError(StorageError):
    """An export that cannot be produced: mixed robots, a missing optional package, bad input."""


class MissingDependencyError(ExportError):
    """An optional package an export needs (``rerun``, ``h5py``, ``pandas``) is not installed."""
