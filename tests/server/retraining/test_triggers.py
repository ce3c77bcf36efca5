"""The scheduler's triggers and the database's once-only rules, on SQLite and PostgreSQL: K
corrective episodes since the last job, a cron slot fired once, a request refused while a job is
active, a job claimed once, a dead server's job failed with why, a queued job cancelled."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

import pytest

from server.retraining.scheduler import evaluate_triggers, request_job
from storage.db import (
    Database,
    append_control_segment,
    create_episode,
    create_session,
    finish_episode,
)
from storage.db.retrain_jobs import (
    claim_next_job,
    fail_orphaned_jobs,
    finish_job,
    list_jobs,
    request_cancel,
    set_schedule,
)
from storage.errors import ConflictError

TASK = "pick_place"


def corrective_episode(db: Database, corrected: bool = True) -> None:
    """A finished autonomy episode with (or without) a human:correction segment."""
    with db.transaction() as tx:
        session = create_session(tx, task=TASK, robot="xarm7_ability", mode="autonomy")
        episode = create_episode(tx, session.id)
        append_control_segment(tx, episode.id, source="policy:task", trigger="manual",
                               start_step=0)
        if corrected:
            append_control_segment(tx, episode.id, source="human:correction",
                                   trigger="takeover:button", start_step=10)
        finish_episode(tx, episode.id, status="succeeded", step_count=20)


def jobs(db: Database) -> list[tuple[str, str]]:
    with db.read() as tx:
        return [(str(j.trigger), str(j.status)) for j in list_jobs(tx, task=TASK)]


def test_k_corrective_episodes_queue_one_job_then_count_again(database: Database) -> None:
    with database.transaction() as tx:
        set_schedule(tx, TASK, corrective_episodes=2)
    corrective_episode(database)
    corrective_episode(database, corrected=False)  # not corrective: does not count
    assert evaluate_triggers(database) == []
    corrective_episode(database)
    assert len(evaluate_triggers(database)) == 1
    assert evaluate_triggers(database) == []  # a job is queued: no second one
    assert jobs(database) == [("corrective_episodes", "queued")]
    with database.transaction() as tx:
        finish_job(tx, list_jobs(tx)[0].id, status="succeeded")
    assert evaluate_triggers(database) == []  # the two episodes were before that job
    corrective_episode(database)
    corrective_episode(database)
    assert len(evaluate_triggers(database)) == 1


def test_a_cron_slot_fires_once(database: Database) -> None:
    with database.transaction() as tx:
        set_schedule(tx, TASK, cron="*/10 * * * *")
    now = datetime.now(UTC)
    assert evaluate_triggers(database, now) == []  # no slot since the schedule was set
    later = now + timedelta(minutes=10)
    assert len(evaluate_triggers(database, later)) == 1
    with database.transaction() as tx:
        finish_job(tx, list_jobs(tx)[0].id, status="failed")
    assert evaluate_triggers(database, later) == []  # the same slot: spent
    assert len(evaluate_triggers(database, later + timedelta(minutes=10))) == 1
    assert [t for t, _ in jobs(database)] == ["cron", "cron"]


def test_a_request_is_refused_while_a_job_is_active_and_a_job_is_claimed_once(
        database: Database) -> None:
    request_job(database, TASK, requested_by="trent")
    with pytest.raises(ConflictError, match="already has a queued or running job"):
        request_job(database, TASK, requested_by="admin")
    with database.transaction() as tx:
        first = claim_next_job(tx, "host-a:1")
    with database.transaction() as tx:
        second = claim_next_job(tx, "host-b:2")
    assert first is not None and first.claimed_by == "host-a:1" and second is None
    assert jobs(database) == [("request", "running")]


def test_a_dead_servers_job_is_failed_with_why(database: Database) -> None:
    request_job(database, TASK, requested_by="trent")
    with database.transaction() as tx:
        job = claim_next_job(tx, "here:4242")
        assert job is not None
    now = datetime.now(UTC)
    with database.transaction() as tx:  # alive or unknown, and beating: left alone
        for alive in (True, None):
            assert fail_orphaned_jobs(tx, claimant_alive=lambda c, a=alive: a,
                                      stale_before=now - timedelta(minutes=1)) == []
    with database.transaction() as tx:
        failed = fail_orphaned_jobs(tx, claimant_alive=lambda c: False, stale_before=now)
        assert [j.id for j in failed] == [job.id]
        assert "here:4242" in (failed[0].error or "") and failed[0].promoted is False


def test_cancelling_a_queued_job_ends_it_and_frees_the_task(database: Database) -> None:
    job = request_job(database, TASK, requested_by="trent")
    with database.transaction() as tx:
        assert str(request_cancel(tx, job.id).status) == "cancelled"
    request_job(database, TASK, requested_by="trent")  # no longer active: a new one is fine
    assert [s for _, s in jobs(database)] == ["queued", "cancelled"]
