"""File-system steps that make a recording survive ``kill -9`` and power loss.

``fsync`` on a file makes its bytes durable, but a file that was just created or renamed is only
reachable after its *directory* is fsynced as well (POSIX leaves that to the caller).
"""

from __future__ import annotations

import os
from pathlib import Path

from storage.recording.errors import InvalidRecordError

#: Suffix of a recording that is still being written (or was cut short by a crash).
PARTIAL_SUFFIX = ".partial"
#: Suffix of a file that recovery is writing; never left behind once recovery returns.
RECOVERING_SUFFIX = ".recovering"


def partial_path(final: Path) -> Path:
    """Where the recording of ``final`` lives while it is being written."""
    return final.with_name(final.name + PARTIAL_SUFFIX)


def final_path_of_partial(partial: Path) -> Path:
    """Inverse of :func:`partial_path`."""
    if not partial.name.endswith(PARTIAL_SUFFIX):
        raise InvalidRecordError(f"{partial} is not a partial recording (*{PARTIAL_SUFFIX})")
    return partial.with_name(partial.name[: -len(PARTIAL_SUFFIX)])


def fsync_directory(directory: Path) -> None:
    """Make creations, renames and deletions in ``directory`` durable."""
    fd = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def publish(temporary: Path, final: Path) -> None:
    """Atomically move a fully written, fsynced ``temporary`` to ``final`` and make it durable."""
    os.replace(temporary, final)
    fsync_directory(final.parent)
