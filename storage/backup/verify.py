"""`verify_deployment`: every indexed episode's recording is stored, readable and complete."""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from sqlalchemy import select

from storage.backup.archive import Progress
from storage.db import Database
from storage.db.models import EpisodeRow
from storage.errors import StorageError
from storage.objectstore import ObjectStore
from storage.recording.reader import read_recording_info


@dataclass
class VerifyReport:
    episodes: int = 0
    recordings_checked: int = 0
    steps: int = 0
    problems: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems


def verify_deployment(database: Database, store: ObjectStore,
                      progress: Progress = lambda _: None) -> VerifyReport:
    """Read back every episode that names a recording: the object exists, the MCAP file opens
    as a finished Tandem recording, and its step count equals the index's."""
    report = VerifyReport()
    with database.read() as tx:
        rows = [(row.id, row.recording_key, row.step_count)
                for row in tx.scalars(select(EpisodeRow).order_by(EpisodeRow.id))]
    report.episodes = len(rows)
    with tempfile.TemporaryDirectory(prefix="tandem-verify-") as scratch:
        for episode_id, key, indexed_steps in rows:
            if key is None:
                continue
            if not store.exists(key):
                report.problems.append(f"episode {episode_id}: recording {key} is not stored")
                continue
            local = Path(scratch) / "recording.mcap"
            try:
                store.get_file(key, local)
                info = read_recording_info(local)
            except (StorageError, OSError) as exc:
                report.problems.append(f"episode {episode_id}: {key} does not read: {exc}")
                continue
            report.recordings_checked += 1
            report.steps += info.step_count
            if info.step_count != indexed_steps:
                report.problems.append(f"episode {episode_id}: {key} holds {info.step_count} "
                                       f"steps, the index says {indexed_steps}")
            if report.recordings_checked % 25 == 0:
                progress(f"verified {report.recordings_checked} recordings")
    return report
