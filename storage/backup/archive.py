"""`create_backup` and `restore_backup`: the database dump plus the objects, with a manifest."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from pathlib import Path

from sqlalchemy import make_url

from storage.backup.database import dump_database, restore_database
from storage.backup.errors import BackupError
from storage.objectstore import ObjectStore

MANIFEST = "manifest.json"
OBJECTS_DIR = "objects"
OBJECT_PREFIXES = ("recordings/", "policies/")
"""What Tandem keeps in the object store: finished recordings (the session journal publishes
them) and registered policy checkpoints. With the embedded default the store is the data
directory, which also holds the SQLite file, logs and assets: those are not objects."""

Progress = Callable[[str], None]


@dataclass(frozen=True)
class BackedUpObject:
    key: str
    size: int
    sha256: str


@dataclass(frozen=True)
class BackupManifest:
    created_at: str
    database_backend: str
    database_file: str
    objects: list[BackedUpObject] = field(default_factory=list)

    @property
    def object_bytes(self) -> int:
        return sum(item.size for item in self.objects)

    def write(self, directory: Path) -> None:
        (directory / MANIFEST).write_text(json.dumps(asdict(self), indent=1))

    @classmethod
    def read(cls, directory: Path) -> BackupManifest:
        path = directory / MANIFEST
        if not path.exists():
            raise BackupError(f"{directory} is not a Tandem backup (no {MANIFEST})")
        try:
            body = json.loads(path.read_text())
            objects = [BackedUpObject(**item) for item in body.pop("objects")]
            return cls(objects=objects, **body)
        except (ValueError, TypeError, KeyError) as exc:
            raise BackupError(f"{path} is not a readable backup manifest: {exc}") from exc


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _object_path(directory: Path, key: str) -> Path:
    path = (directory / OBJECTS_DIR / key).resolve()
    if not path.is_relative_to((directory / OBJECTS_DIR).resolve()):
        raise BackupError(f"object key {key!r} escapes the backup directory")
    return path


def create_backup(database_url: str, store: ObjectStore, directory: Path,
                  progress: Progress = lambda _: None) -> BackupManifest:
    """Dump the database and copy every object under `OBJECT_PREFIXES` into ``directory``
    (created; it must be empty). The database goes first: an object written after the dump is
    one more file, never an index row pointing at nothing."""
    directory.mkdir(parents=True, exist_ok=True)
    if any(directory.iterdir()):
        raise BackupError(f"{directory} is not empty: back up into a new directory")
    dump = dump_database(database_url, directory)
    progress(f"database: {dump.name} ({dump.stat().st_size / 1e6:.1f} MB)")
    objects: list[BackedUpObject] = []
    for prefix in OBJECT_PREFIXES:
        for info in store.list(prefix):
            target = _object_path(directory, info.key)
            target.parent.mkdir(parents=True, exist_ok=True)
            store.get_file(info.key, target)
            objects.append(BackedUpObject(info.key, target.stat().st_size, _sha256(target)))
            if len(objects) % 50 == 0:
                progress(f"objects: {len(objects)} copied")
    manifest = BackupManifest(
        created_at=datetime.now(UTC).isoformat(timespec="seconds"),
        database_backend=make_url(database_url).get_backend_name(),
        database_file=dump.name, objects=objects)
    manifest.write(directory)
    progress(f"objects: {len(objects)} ({manifest.object_bytes / 1e6:.1f} MB)")
    return manifest


def restore_backup(directory: Path, database_url: str, store: ObjectStore,
                   progress: Progress = lambda _: None) -> BackupManifest:
    """Put a backup back: each object is checked against its manifest digest before it is
    uploaded (a corrupt backup stops before it overwrites anything), then the database."""
    manifest = BackupManifest.read(directory)
    backend = make_url(database_url).get_backend_name()
    if backend != manifest.database_backend:
        raise BackupError(f"the backup holds a {manifest.database_backend} database; "
                          f"cannot restore it into {backend}")
    for item in manifest.objects:
        path = _object_path(directory, item.key)
        if not path.exists() or _sha256(path) != item.sha256:
            raise BackupError(f"backup object {item.key} is missing or damaged (digest differs)")
    for count, item in enumerate(manifest.objects, 1):
        store.put_file(item.key, _object_path(directory, item.key))
        if count % 50 == 0:
            progress(f"objects: {count}/{len(manifest.objects)} restored")
    progress(f"objects: {len(manifest.objects)} restored")
    restore_database(database_url, directory)
    progress(f"database: restored from {manifest.database_file}")
    return manifest
