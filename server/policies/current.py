"""Which task-policy checkpoint a retraining fine-tunes from: "the current version".

One function, so that what "current" means changes in one place: the *promoted* ``task_<task>``
version (what sessions run: `storage.db.releases`, moved by the retraining gate, a pin or a
rollback), else the shipped ``policies/checkpoints/task_<task>.pt``. A version registered but
not promoted (a refused regression) is never fine-tuned from.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from storage.db import Database
from storage.db.releases import promoted_version
from storage.objectstore import ObjectStore


@dataclass(frozen=True)
class CurrentTaskCheckpoint:
    """The checkpoint file, the label sessions record for it, and its version id (None: the
    shipped file, which is no registered version)."""

    path: Path
    label: str
    version_id: str | None


def current_task_checkpoint(database: Database, store: ObjectStore, task: str,
                            cache_dir: Path) -> CurrentTaskCheckpoint:
    """The current `task` policy, its registered checkpoint fetched into `cache_dir`."""
    from policies.task.checkpoint import default_task_path, registry_kind
    from server.policies.versions import shipped_label

    kind = registry_kind(task)
    with database.read() as tx:
        latest = promoted_version(tx, kind)
        found = None if latest is None else (latest.checkpoint_key, latest.label, str(latest.id),
                                             latest.version)
    if found is None:
        shipped = default_task_path(task)
        return CurrentTaskCheckpoint(shipped, shipped_label(kind, shipped), None)
    key, label, version_id, number = found
    cache_dir.mkdir(parents=True, exist_ok=True)
    path = store.get_file(key, cache_dir / f"{kind}-{number}.pt")
    return CurrentTaskCheckpoint(path, label, version_id)
