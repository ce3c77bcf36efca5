"""Retraining jobs in their own processes, through the scheduler a server runs: a job freezes,
runs the command, gates and promotes; a job whose process is killed (-9) is marked failed and
leaves the policy in place; a cancelled one is stopped; a dataset too small is a failure that
says so. The command is `retrain_command.py`, a real small program with `tandem retrain`'s
contract."""

from __future__ import annotations

import os
import signal
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from server.retraining.scheduler import RetrainScheduler, request_job
from server.settings import RetrainSettings, TandemSettings
from storage.db import Database, RetrainJob, upgrade_database
from storage.db.releases import promoted_version
from storage.db.retrain_jobs import get_job, request_cancel

COMMAND = ["{python}", str(Path(__file__).with_name("retrain_command.py"))]
KIND = "task_pick_place"


@pytest.fixture
def scheduler(tmp_path: Path) -> Iterator[RetrainScheduler]:
    settings = TandemSettings(data_dir=tmp_path, retrain=RetrainSettings(
        command=COMMAND, gate_seeds=[23000], gate_max_steps=5, poll_s=0.2))
    assert settings.database_url is not None
    upgrade_database(settings.database_url)
    database = Database.open(settings.database_url)
    scheduler = RetrainScheduler(settings, database)
    try:
        yield scheduler
    finally:
        scheduler.stop()
        database.close()


def job(scheduler: RetrainScheduler, job_id: uuid.UUID) -> RetrainJob:
    with scheduler.database.read() as tx:
        return get_job(tx, job_id)


def tick_until(scheduler: RetrainScheduler, job_id: uuid.UUID,
               done: Callable[[RetrainJob], bool], timeout: float = 120) -> RetrainJob:
    deadline = time.monotonic() + timeout
    while True:
        scheduler.tick()
        row = job(scheduler, job_id)
        if done(row):
            return row
        assert time.monotonic() < deadline, (row.status, row.log_tail, row.error)
        time.sleep(0.2)


def finished(row: RetrainJob) -> bool:
    return str(row.status) in ("succeeded", "failed", "cancelled")


def in_command(row: RetrainJob) -> bool:
    return "training on" in (row.progress_text or "")


@pytest.mark.slow  # the gate loads two policies and builds a simulated workcell (~25-40 s)
def test_a_job_freezes_retrains_gates_and_promotes(scheduler: RetrainScheduler) -> None:
    queued = request_job(scheduler.database, "pick_place", requested_by="trent",
                         config={"gate_max_steps": 5})
    row = tick_until(scheduler, queued.id, finished, timeout=400)
    assert str(row.status) == "succeeded", (row.error, row.log_tail)
    assert row.promoted is True and row.dataset_id is not None
    gate = row.result["gate"]
    assert gate["seeds"] == [23000]
    assert gate["candidate"]["label"] == "task_pick_place@1"
    assert gate["incumbent"]["label"].startswith("task_pick_place@shipped")
    # Both sides ran as sessions run them: grasps handed to the promoted (here shipped) grasp
    # policy.
    assert gate["grasp_handoff"].startswith("grasp@shipped"), gate
    assert f"grasps handed to {gate['grasp_handoff']}" in gate["reason"]
    assert "progress 2/2 retrain: registered task_pick_place@1" in row.log_tail
    with scheduler.database.read() as tx:
        current = promoted_version(tx, KIND)
        assert current is not None and str(current.id) == row.result["policy_version_id"]


@pytest.mark.slow  # two policies on one full gate episode each (~30 s)
def test_a_regression_is_refused_with_both_sets_of_figures(scheduler: RetrainScheduler) -> None:
    from storage.db.releases import list_release_events

    # Seed 23005: the shipped policy succeeds in 163 steps; the broken copy cannot.
    queued = request_job(scheduler.database, "pick_place", requested_by="trent", config={
        "retrain_args": ["--broken"], "gate_seeds": [23005], "gate_max_steps": 250})
    row = tick_until(scheduler, queued.id, finished, timeout=400)
    assert str(row.status) == "succeeded" and row.promoted is False, (row.error, row.log_tail)
    gate = row.result["gate"]
    assert gate["candidate"]["successes"] == 0 and gate["incumbent"]["successes"] == 1
    assert "a regression" in gate["reason"]
    with scheduler.database.read() as tx:
        assert promoted_version(tx, KIND) is None  # the shipped checkpoint still runs
        refused = list_release_events(tx, kind=KIND)[0]
        assert refused.action == "refused" and refused.job_id == queued.id
        assert refused.figures["incumbent"]["per_seed"][0]["success"] is True
        assert refused.figures["candidate"]["per_seed"][0]["success"] is False
        # Each outcome names the seed's object: where the gate's failures cluster.
        assert refused.figures["incumbent"]["per_seed"][0]["object_id"] == "superellipsoid_00"


def test_a_killed_job_process_is_failed_and_nothing_is_promoted(
        scheduler: RetrainScheduler) -> None:
    queued = request_job(scheduler.database, "pick_place", requested_by="trent",
                         config={"retrain_args": ["--sleep", "60"]})
    running = tick_until(scheduler, queued.id, in_command)
    assert running.pid is not None and running.claimed_by == scheduler.claimant
    os.kill(running.pid, signal.SIGKILL)
    row = tick_until(scheduler, queued.id, finished)
    assert str(row.status) == "failed" and "killed by signal 9" in (row.error or "")
    with scheduler.database.read() as tx:
        assert promoted_version(tx, KIND) is None  # still the shipped checkpoint


def test_cancel_stops_a_running_job(scheduler: RetrainScheduler, tmp_path: Path) -> None:
    marker = tmp_path / "ran"
    queued = request_job(scheduler.database, "pick_place", requested_by="trent",
                         config={"retrain_args": ["--sleep", "60", "--marker", str(marker)]})
    tick_until(scheduler, queued.id, in_command)
    with scheduler.database.transaction() as tx:
        request_cancel(tx, queued.id)
    row = tick_until(scheduler, queued.id, finished, timeout=30)
    assert str(row.status) == "cancelled"
    pid = int(marker.read_text().split()[0])  # the command itself is gone too
    deadline = time.monotonic() + 10
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(pid)


def test_a_job_cancelled_during_its_gate_promotes_nothing(scheduler: RetrainScheduler) -> None:
    # Two full-length gate episodes per policy (seeds the shipped policy does not finish).
    queued = request_job(scheduler.database, "pick_place", requested_by="trent",
                         config={"gate_seeds": [23000, 23002], "gate_max_steps": 600})
    tick_until(scheduler, queued.id, lambda r: (r.progress_text or "").startswith("gate"),
               timeout=120)
    with scheduler.database.transaction() as tx:
        request_cancel(tx, queued.id)
    row = tick_until(scheduler, queued.id, finished, timeout=60)
    assert str(row.status) == "cancelled" and row.promoted is not True
    with scheduler.database.read() as tx:
        assert promoted_version(tx, KIND) is None


def test_a_dataset_too_small_fails_the_job_saying_so(scheduler: RetrainScheduler) -> None:
    queued = request_job(scheduler.database, "pick_place", requested_by="trent",
                         config={"retrain_args": ["--exit", "2"]})
    row = tick_until(scheduler, queued.id, finished)
    assert str(row.status) == "failed"
    assert row.error is not None and row.error.startswith("dataset too small")
    assert "has 0 episodes; needs 1" in row.error


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as stat:  # a zombie is gone for our purpose
        return stat.read().split()[2] != "Z"




def test_a_pinned_kind_records_the_new_version_refused(scheduler: RetrainScheduler) -> None:
    from storage.db.releases import list_release_events, pin_version

    with scheduler.database.transaction() as tx:
        pin_version(tx, KIND, actor="alice")  # pinned to the shipped checkpoint
    queued = request_job(scheduler.database, "pick_place", requested_by="trent")
    row = tick_until(scheduler, queued.id, finished, timeout=120)
    assert str(row.status) == "succeeded" and row.promoted is False, row.error
    assert row.result["gate"] == {"skipped": "pinned"}
    with scheduler.database.read() as tx:
        assert promoted_version(tx, KIND) is None
        refused = list_release_events(tx, kind=KIND)[0]
        assert (refused.action, str(refused.version_id)) == (
            "refused", row.result["policy_version_id"])
        assert refused.job_id == queued.id and "pinned" in (refused.reason or "")


def test_the_real_retrain_command_refuses_an_empty_dataset(tmp_path: Path) -> None:
    settings = TandemSettings(data_dir=tmp_path, retrain=RetrainSettings(poll_s=0.2))
    assert settings.database_url is not None
    upgrade_database(settings.database_url)
    database = Database.open(settings.database_url)
    scheduler = RetrainScheduler(settings, database)  # `python -m server.cli retrain`
    try:
        queued = request_job(database, "pick_place", requested_by="trent")
        row = tick_until(scheduler, queued.id, finished, timeout=120)
    finally:
        scheduler.stop()
        database.close()
    assert str(row.status) == "failed", row.log_tail
    assert row.error is not None and row.error.startswith("dataset too small"), row.error
    with Database.open(settings.database_url) as again, again.read() as tx:
        assert promoted_version(tx, KIND) is None


def test_a_job_process_exits_cleanly_with_its_parent_still_watching(tmp_path: Path) -> None:
    """With the server's end of its stdin still open at exit, a job process ends with its own
    status. Its parent-watch thread once blocked in a buffered read of stdin, and the
    interpreter aborted on that reader's lock at shutdown (SIGABRT) after every job."""
    import subprocess
    import sys

    upgrade_database(f"sqlite:///{tmp_path / 'tandem.db'}")
    missing = uuid.uuid4()
    child = subprocess.Popen([sys.executable, "-m", "server.retraining.job", str(missing)],
                             stdin=subprocess.PIPE, stderr=subprocess.PIPE,
                             env={**os.environ, "TANDEM_DATA_DIR": str(tmp_path)})
    try:
        code = child.wait(timeout=120)
        assert child.stderr is not None
        err = child.stderr.read().decode()
    finally:
        assert child.stdin is not None
        child.stdin.close()
    assert code == 2, err
    assert "Fatal Python error" not in err
    assert err.strip() == f"python -m server.retraining.job: no retrain job with id {missing}"
