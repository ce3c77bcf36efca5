"""Backups of a deployment: the index database plus every object of the object store.

A backup is a directory: ``database.pgdump`` (PostgreSQL's custom format, from ``pg_dump``) or
``database.sqlite`` (SQLite's online backup), ``objects/<key>`` for every stored object, and
``manifest.json`` listing each object's size and SHA-256 so a restore can prove it put back
what was taken. `verify_deployment` checks, after a restore, that every indexed episode's
recording is in the store, readable, and holds the steps the index says.
"""

from storage.backup.archive import BackupManifest, create_backup, restore_backup
from storage.backup.errors import BackupError
from storage.backup.verify import VerifyReport, verify_deployment

__all__ = [
    "BackupError",
    "BackupManifest",
    "VerifyReport",
    "create_backup",
    "restore_backup",
    "verify_deployment",
]
