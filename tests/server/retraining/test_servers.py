"""Real `tandem serve` processes and their schedulers: three servers on one PostgreSQL see the
same trigger and the job runs once; a server killed with -9 takes its job process with it, and
the job is marked failed, with why, when the server starts again; a server that only queues
leaves the job to a `tandem retraining worker` (a trainer host)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Callable
from pathlib import Path

import pytest

from server.launcher import ServerProcess
from server.retraining.scheduler import request_job
from storage.db import Database, RetrainJob, upgrade_database
from storage.db.releases import promoted_version
from storage.db.retrain_jobs import get_job, list_jobs, set_schedule
from tests.fixtures.postgres import PostgresServer
from tests.server.retraining.test_triggers import corrective_episode

pytestmark = pytest.mark.slow  # two or three server starts

COMMAND = json.dumps(["{python}", str(Path(__file__).with_name("retrain_command.py"))])
SECRET = "retraining-tests-" + "s3cr3t" * 5


def env(database_url: str, store: Path) -> dict[str, str]:
    return {"TANDEM_DATABASE_URL": database_url, "TANDEM_OBJECT_STORE_URL": str(store),
            "TANDEM_SECRET": SECRET, "TANDEM_RETRAIN__POLL_S": "0.3",
            "TANDEM_RETRAIN__COMMAND": COMMAND, "TANDEM_RECORD_POINTS": "0"}


def wait_for(database: Database, job_id: uuid.UUID, done: Callable[[RetrainJob], bool],
             timeout: float = 90) -> RetrainJob:
    deadline = time.monotonic() + timeout
    while True:
        with database.read() as tx:
            row = get_job(tx, job_id)
        if done(row):
            return row
        assert time.monotonic() < deadline, (row.status, row.error, row.log_tail)
        time.sleep(0.3)


def test_three_servers_on_one_postgresql_run_a_triggered_job_once(
        postgres_server: PostgresServer, tmp_path: Path) -> None:
    url = postgres_server.create_database()
    upgrade_database(url)
    database = Database.open(url)
    marker = tmp_path / "runs"
    servers = [ServerProcess(tmp_path / name, env(url, tmp_path / "store")) for name in "abc"]
    try:
        with database.transaction() as tx:  # each run appends to the marker, then exits 2
            set_schedule(tx, "pick_place", corrective_episodes=1, config={
                "retrain_args": ["--marker", str(marker), "--sleep", "1", "--exit", "2"]})
        for server in servers:
            server.start()
        corrective_episode(database)  # every scheduler sees it at its next look
        deadline = time.monotonic() + 60
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.2)
        with database.read() as tx:
            jobs = list_jobs(tx, task="pick_place")
        assert len(jobs) == 1, [(j.id, j.claimed_by) for j in jobs]
        job = wait_for(database, jobs[0].id, lambda r: str(r.status) == "failed")
        assert job.error is not None and job.error.startswith("dataset too small")
        pids = {str(s.process.pid) for s in servers if s.process is not None}
        assert (job.claimed_by or "").rpartition(":")[2] in pids
        time.sleep(2.0)  # several more looks by each: nothing runs again
        with database.read() as tx:
            assert len(list_jobs(tx, task="pick_place")) == 1
        assert len(marker.read_text().split()) == 1  # the command ran once
    finally:
        for server in servers:
            server.stop()
        database.close()
        postgres_server.drop_database(url)


def test_a_server_killed_mid_job_leaves_it_failed_on_restart(tmp_path: Path) -> None:
    data = tmp_path / "data"
    url = f"sqlite:///{data / 'tandem.db'}"
    data.mkdir()
    upgrade_database(url)
    database = Database.open(url)
    marker = tmp_path / "runs"
    try:
        server = ServerProcess(data, env(url, data))
        server.start()
        job = request_job(database, "pick_place", requested_by="test", config={
            "retrain_args": ["--marker", str(marker), "--sleep", "120"]})
        running = wait_for(database, job.id, lambda r: marker.exists() and r.pid is not None)
        assert server.process is not None
        server.process.send_signal(signal.SIGKILL)
        server.process.wait(10)
        deadline = time.monotonic() + 15  # the job process sees the server's pipe close
        while _alive(running.pid) and time.monotonic() < deadline:
            time.sleep(0.2)
        assert not _alive(running.pid)
        command = int(marker.read_text().split()[0])
        assert not _alive(command)
        with database.read() as tx:
            assert str(get_job(tx, job.id).status) == "running"  # nobody has looked yet
        with ServerProcess(data, env(url, data)).running():
            failed = wait_for(database, job.id, lambda r: str(r.status) == "failed", 30)
        assert "stopped while the job was running" in (failed.error or "")
        with database.read() as tx:
            assert promoted_version(tx, "task_pick_place") is None
    finally:
        database.close()


def _alive(pid: int | None) -> bool:
    if pid is None:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_a_trainer_worker_claims_what_servers_only_queue(tmp_path: Path) -> None:
    data = tmp_path / "data"
    url = f"sqlite:///{data / 'tandem.db'}"
    data.mkdir()
    upgrade_database(url)
    database = Database.open(url)
    marker = tmp_path / "runs"
    worker = None
    try:
        server = ServerProcess(data, {**env(url, data), "TANDEM_RETRAIN__RUN_JOBS": "false"})
        with server.running():
            job = request_job(database, "pick_place", requested_by="test", config={
                "retrain_args": ["--marker", str(marker), "--exit", "2"]})
            time.sleep(1.5)  # several looks: the server queues but does not claim
            with database.read() as tx:
                assert str(get_job(tx, job.id).status) == "queued"
            worker = subprocess.Popen(
                [sys.executable, "-m", "server.cli", "retraining", "worker"],
                env={**os.environ, **env(url, data), "TANDEM_DATA_DIR": str(data)},
                stderr=subprocess.PIPE, text=True)
            done = wait_for(database, job.id, lambda r: str(r.status) == "failed", 60)
        assert done.error is not None and done.error.startswith("dataset too small")
        assert (done.claimed_by or "").endswith(f":{worker.pid}")
        assert len(marker.read_text().split()) == 1
        worker.send_signal(signal.SIGTERM)
        assert worker.wait(30) == 0
        assert worker.stderr is not None and "claiming jobs" in worker.stderr.read()
    finally:
        if worker is not None and worker.poll() is None:
            worker.kill()
        database.close()
