"""Revision 0007: policy releases and their history, retraining schedules and jobs; a task has
one queued or running job at most (a partial unique index), and the downgrade takes the tables
away."""

from __future__ import annotations

import uuid

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError

from storage.db import downgrade_database, upgrade_database
from storage.db.engine import create_database_engine
from tests.migrations.schema import tables

NEW = {"policy_releases", "policy_release_events", "retrain_schedules", "retrain_jobs"}


def _insert_job(url: str, status: str) -> None:
    key = (lambda u: u.hex) if url.startswith("sqlite") else str
    engine = create_database_engine(url)
    try:
        with engine.begin() as tx:
            tx.execute(text(
                "INSERT INTO retrain_jobs (id, task, trigger, status, config, cancel_requested, "
                "progress_done, progress_total, log_tail, result, created_at) VALUES (:id, "
                "'pick_place', 'request', :status, '{}', false, 0, 0, '', '{}', "
                "'2027-01-01 00:00:00')"), {"id": key(uuid.uuid4()), "status": status})
    finally:
        engine.dispose()


def test_0007_adds_the_tables_and_one_active_job_per_task(database_url: str) -> None:
    upgrade_database(database_url, "0006")
    assert not NEW & tables(database_url)
    assert upgrade_database(database_url, "0007") == "0007"
    assert NEW <= tables(database_url)

    _insert_job(database_url, "succeeded")
    _insert_job(database_url, "failed")  # finished jobs: any number
    _insert_job(database_url, "queued")
    with pytest.raises(IntegrityError):
        _insert_job(database_url, "running")  # a second active job of the same task

    downgrade_database(database_url, "0006")
    assert not NEW & tables(database_url)
