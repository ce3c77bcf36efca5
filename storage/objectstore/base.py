"""The object store contract: flat keys -> immutable blobs (recordings, checkpoints, exports).

Keys look like relative POSIX paths (``recordings/<session>/<episode>.mcap``) and mean the same
in every store. A key is refused (:class:`InvalidObjectKeyError`) unless it is 1-1024 UTF-8
bytes of non-empty ``/``-separated parts, none starting with ``.`` (so no ``.`` / ``..``
traversal and room for the store's own bookkeeping), with no backslash or control character.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import BinaryIO

from storage.errors import InvalidObjectKeyError

MAX_KEY_BYTES = 1024  # S3's limit; the local store keeps the same so keys move between stores


@dataclass(frozen=True)
class ObjectInfo:
    """What a store knows about one object."""

    key: str
    size: int  # bytes
    modified: datetime  # aware UTC


def validate_key(key: str) -> str:
    """``key`` unchanged if it is a clean object key, else :class:`InvalidObjectKeyError`."""
    if not isinstance(key, str) or not key:
        raise InvalidObjectKeyError(f"an object key must be a non-empty string, got {key!r}")
    if len(key.encode("utf-8", errors="surrogatepass")) > MAX_KEY_BYTES:
        raise InvalidObjectKeyError(f"object key longer than {MAX_KEY_BYTES} bytes: {key[:60]}...")
    if "\\" in key or any(ord(char) < 32 or ord(char) == 127 for char in key):
        raise InvalidObjectKeyError(f"object key has a backslash or control character: {key!r}")
    for part in key.split("/"):
        if not part:
            raise InvalidObjectKeyError(
                f"object key has an empty part (leading, trailing or //): {key!r}"
            )
        if part.startswith("."):
            raise InvalidObjectKeyError(f"object key part starts with '.': {key!r}")
    return key


def validate_prefix(prefix: str) -> str:
    """A listing prefix: empty, or the start of a valid key (it may end with ``/``)."""
    if prefix == "":
        return prefix
    validate_key(prefix[:-1] if prefix.endswith("/") and len(prefix) > 1 else prefix)
    return prefix


class ObjectStore(ABC):
    """Where Tandem keeps blobs. Writes are atomic: a reader sees the old object or the new one.

    Every method raises :class:`storage.errors.ObjectStoreError` subclasses only:
    :class:`ObjectNotFoundError` for a missing key, :class:`InvalidObjectKeyError` for a bad
    one, plain :class:`ObjectStoreError` when the backend fails.
    """

    @abstractmethod
    def put_bytes(self, key: str, data: bytes) -> ObjectInfo:
        """Store ``data`` under ``key``, replacing any object there."""

    @abstractmethod
    def put_file(self, key: str, path: Path | str) -> ObjectInfo:
        """Store the file at ``path`` under ``key`` (streamed: large recordings are fine)."""

    @abstractmethod
    def get(self, key: str) -> bytes:
        """The whole object."""

    @abstractmethod
    def open(self, key: str) -> BinaryIO:
        """A readable binary stream of the object; close it (it is a context manager)."""

    def get_file(self, key: str, path: Path | str) -> Path:
        """Copy the object to ``path`` (parents created), streaming; returns the path."""
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        with self.open(key) as source, target.open("wb") as sink:
            while chunk := source.read(1 << 20):
                sink.write(chunk)
        return target

    @abstractmethod
    def stat(self, key: str) -> ObjectInfo:
        """Size and modification time of the object."""

    @abstractmethod
    def exists(self, key: str) -> bool:
        """Whether an object is stored under ``key``."""

    @abstractmethod
    def list(self, prefix: str = "") -> Iterator[ObjectInfo]:
        """Objects whose key starts with ``prefix`` (plain string prefix), sorted by key."""

    @abstractmethod
    def delete(self, key: str) -> None:
        """Remove the object; deleting a missing key is not an error (as in S3)."""

    @abstractmethod
    def url(self, key: str, *, expires_s: int = 3600) -> str:
        """A URL a client can fetch the object from (``file://`` locally, presigned on S3)."""
