"""One retraining round with the real pieces: autonomy episodes recorded by the session worker
(the real simulator and task policy, an operator taking over, correcting and handing back),
indexed as the server indexes them; then a job of the scheduler freezes them, runs the real
`tandem retrain` (fine-tuning the promoted version), checks the version it registered, gates it
against the promoted one and records the decision with both sets of figures."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from server.policies.versions import register_checkpoint
from server.retraining.scheduler import RetrainScheduler, request_job
from server.settings import RetrainSettings, TandemSettings
from sim.workcell import Workcell
from storage.db import Database, upgrade_database
from storage.db.releases import list_release_events, promoted_version
from storage.db.retrain_jobs import get_job
from storage.objectstore import open_object_store
from tests.server.worker.autonomy.session import index_corrected_episodes

pytestmark = pytest.mark.slow  # recording, fine-tuning and the gate (~1-2 min)

KIND = "task_pick_place"


def test_a_round_freezes_retrains_for_real_and_gates(task_checkpoint: Path,
                                                     tmp_path: Path) -> None:
    settings = TandemSettings(data_dir=tmp_path / "data", retrain=RetrainSettings(poll_s=0.3))
    assert settings.database_url is not None
    settings.data_dir.mkdir()
    upgrade_database(settings.database_url)
    database = Database.open(settings.database_url)
    store = open_object_store(str(settings.data_dir))
    scheduler = RetrainScheduler(settings, database)
    try:
        current = register_checkpoint(database, store, KIND, task_checkpoint, promote=True)
        with Workcell("pick_place") as cell:
            index_corrected_episodes(database, store, cell, task_checkpoint, tmp_path)
        queued = request_job(database, "pick_place", requested_by="test", config={
            "retrain_args": ["--epochs", "1", "--min-steps", "50"], "gate_seeds": [23005],
            "gate_max_steps": 250})
        deadline = time.monotonic() + 600
        while True:
            scheduler.tick()
            with database.read() as tx:
                job = get_job(tx, queued.id)
            if str(job.status) not in ("queued", "running"):
                break
            assert time.monotonic() < deadline, job.log_tail
            time.sleep(0.5)
        assert str(job.status) == "succeeded", (job.error, job.log_tail)
        assert job.result["label"] == f"{KIND}@2" and job.result["dataset_hash"]
        assert "progress" in job.log_tail and job.dataset_id is not None
        gate = job.result["gate"]
        assert gate["candidate"]["label"] == f"{KIND}@2"
        assert gate["incumbent"]["label"] == current.label  # against the promoted version
        with database.read() as tx:
            now = promoted_version(tx, KIND)
            assert now is not None
            assert now.label == (f"{KIND}@2" if job.promoted else current.label)
            decided = list_release_events(tx, kind=KIND)[0]
            assert decided.action == ("promoted" if job.promoted else "refused")
            assert decided.figures["seeds"] == [23005] and decided.job_id == queued.id
    finally:
        scheduler.stop()
        database.close()
