"""``LocalObjectStore``: objects as files under one directory (the embedded default)."""

from __future__ import annotations

import os
import shutil
import uuid
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path
from typing import BinaryIO

from storage.errors import ObjectNotFoundError, ObjectStoreError
from storage.objectstore.base import ObjectInfo, ObjectStore, validate_key, validate_prefix

# Writes land here first, then are renamed into place. Keys cannot start with "." so this
# directory never collides with, or appears among, the objects.
INCOMING_DIR = ".incoming"
COPY_CHUNK = 1 << 20


class LocalObjectStore(ObjectStore):
    """Objects under ``root``: key ``a/b.mcap`` is the file ``root/a/b.mcap``.

    Every write goes to a temporary file on the same file system, is fsynced, renamed over the
    key's path and the directory fsynced: after a crash a key holds the old or the new bytes,
    never a torn file, and once ``put_*`` returns the object survives a power cut.
    """

    def __init__(self, root: Path | str) -> None:
        self.root = Path(root).expanduser().resolve()
        try:
            (self.root / INCOMING_DIR).mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ObjectStoreError(f"cannot create the object store at {self.root}: {exc}") from exc

    def __repr__(self) -> str:
        return f"LocalObjectStore({str(self.root)!r})"

    def path(self, key: str) -> Path:
        """The file that holds ``key`` (which may not exist)."""
        return self.root.joinpath(*validate_key(key).split("/"))

    def put_bytes(self, key: str, data: bytes) -> ObjectInfo:
        if not isinstance(data, bytes | bytearray | memoryview):
            raise ObjectStoreError(f"put_bytes takes bytes, got {type(data).__name__}")
        return self._write(key, lambda sink: sink.write(data))

    def put_file(self, key: str, path: Path | str) -> ObjectInfo:
        source = Path(path)
        try:
            with source.open("rb") as handle:
                return self._write(key, lambda sink: shutil.copyfileobj(handle, sink, COPY_CHUNK))
        except FileNotFoundError:
            raise ObjectStoreError(f"put_file: no file at {source}") from None

    def get(self, key: str) -> bytes:
        with self.open(key) as handle:
            return handle.read()

    def open(self, key: str) -> BinaryIO:
        target = self.path(key)
        try:
            return target.open("rb")
        except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
            raise ObjectNotFoundError(f"no object {key!r} in {self.root}") from None
        except OSError as exc:
            raise ObjectStoreError(f"cannot read {key!r}: {exc}") from exc

    def stat(self, key: str) -> ObjectInfo:
        target = self.path(key)
        if not target.is_file():
            raise ObjectNotFoundError(f"no object {key!r} in {self.root}")
        return _info(key, target)

    def exists(self, key: str) -> bool:
        return self.path(key).is_file()

    def list(self, prefix: str = "") -> Iterator[ObjectInfo]:
        validate_prefix(prefix)
        # Walk only the directory the prefix's complete parts name, then filter by string.
        parts = prefix.split("/")[:-1]
        start = self.root.joinpath(*parts)
        if not start.is_dir():
            return iter(())
        found: list[ObjectInfo] = []
        for directory, subdirs, files in os.walk(start):
            if Path(directory) == self.root:
                subdirs[:] = [name for name in subdirs if name != INCOMING_DIR]
            for name in files:
                path = Path(directory, name)
                key = path.relative_to(self.root).as_posix()
                if key.startswith(prefix):
                    found.append(_info(key, path))
        found.sort(key=lambda info: info.key.encode())  # S3 order: by UTF-8 bytes
        return iter(found)

    def delete(self, key: str) -> None:
        target = self.path(key)
        try:
            target.unlink()
        except FileNotFoundError:
            return
        except OSError as exc:
            raise ObjectStoreError(f"cannot delete {key!r}: {exc}") from exc
        # Remove directories the delete left empty, so listing stays cheap; stop at the root.
        parent = target.parent
        while parent != self.root:
            try:
                parent.rmdir()
            except OSError:
                break
            parent = parent.parent

    def url(self, key: str, *, expires_s: int = 3600) -> str:
        return self.path(key).as_uri()

    def _write(self, key: str, fill: object) -> ObjectInfo:
        target = self.path(key)
        incoming = self.root / INCOMING_DIR / uuid.uuid4().hex
        try:
            with incoming.open("wb") as sink:
                fill(sink)  # type: ignore[operator]
                sink.flush()
                os.fsync(sink.fileno())
            target.parent.mkdir(parents=True, exist_ok=True)
            if target.is_dir():
                raise ObjectStoreError(f"{key!r} is a prefix of other objects, not an object")
            os.replace(incoming, target)
            _fsync_directory(target.parent)
        except OSError as exc:
            raise ObjectStoreError(f"cannot write {key!r}: {exc}") from exc
        finally:
            incoming.unlink(missing_ok=True)
        return _info(key, target)


def _info(key: str, path: Path) -> ObjectInfo:
    status = path.stat()
    return ObjectInfo(
        key=key, size=status.st_size, modified=datetime.fromtimestamp(status.st_mtime, UTC)
    )


def _fsync_directory(directory: Path) -> None:
    descriptor = os.open(directory, os.O_RDONLY)
    try:
        os.fsync(descriptor)
    finally:
        os.close(descriptor)
