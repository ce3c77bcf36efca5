"""The one error a backup, restore or verification raises."""

from storage.errors import StorageError


class BackupError(StorageError):
    """A backup could not be written, restored or verified; the message says what and where."""
