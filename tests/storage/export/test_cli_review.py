"""``tandem export`` leaves out what reviewers excluded unless asked, and selects by review tag
(the same `EpisodeFilter` fields as the REST list's)."""

from __future__ import annotations

from pathlib import Path

import h5py

from server.cli import main
from storage.db import (
    Database,
    EpisodeFilter,
    list_episodes,
    set_review,
    sqlite_url_for,
)
from tests.storage.export.test_cli import data_dir  # noqa: F401  (fixture)


def _traj_count(path: Path) -> int:
    with h5py.File(path) as f:
        return len(list(f))


def test_export_omits_excluded_and_selects_by_tag(tmp_path: Path, data_dir: Path  # noqa: F811
                                                  ) -> None:
    with Database.open(sqlite_url_for(data_dir)) as db, db.transaction() as tx:
        finished = [e for e in list_episodes(tx, EpisodeFilter(limit=None, sort="started_at"))
                    if e.status != "running"]
        set_review(tx, finished[0].id, tags=["exclude"], note=None, failure_reason=None,
                   by="test")
        set_review(tx, finished[1].id, tags=["wobbly"], note=None, failure_reason=None,
                   by="test")
    base = ["--data-dir", str(data_dir)]
    assert main(["export", "maniskill", str(tmp_path / "a.h5"), *base]) == 0
    assert _traj_count(tmp_path / "a.h5") == 2  # the excluded one is left out by default
    assert main(["export", "maniskill", str(tmp_path / "b.h5"), *base,
                 "--excluded", "include"]) == 0
    assert _traj_count(tmp_path / "b.h5") == 3
    assert main(["export", "maniskill", str(tmp_path / "c.h5"), *base, "--tags", "wobbly"]) == 0
    assert _traj_count(tmp_path / "c.h5") == 1
