"""`tandem retrain --nproc 2`: two processes under torchrun (gloo on the CPU) train one policy
and end with bit-identical weights; the job reads its dataset version from the embedded
defaults (SQLite, a local store) and from PostgreSQL with an S3 object store alike."""

from __future__ import annotations

import json
import subprocess
import sys
import uuid
from pathlib import Path

import pytest

from storage.db import Database, list_policy_versions
from tests.fixtures.postgres import PostgresServer
from tests.storage.autonomy_recordings import Plan, Storage
from tests.storage.objectstore.conftest import REGION


def test_two_processes_agree_on_every_parameter(tmp_path: Path) -> None:
    _two_processes(Storage(tmp_path))  # SQLite and a local store: the embedded defaults


@pytest.mark.slow  # 35 s: PostgreSQL and moto beside the two trainers on 2 cores
def test_two_processes_read_postgresql_and_s3(tmp_path: Path, postgres_server: PostgresServer,
                                              s3_endpoint: str) -> None:
    url = postgres_server.create_database()
    try:
        _two_processes(Storage(tmp_path, url=url, store_url=(
            f"s3://tandem-{uuid.uuid4().hex[:12]}/lab?endpoint_url={s3_endpoint}"
            f"&region={REGION}&create_bucket=true")))
    finally:
        postgres_server.drop_database(url)


def _two_processes(storage: Storage) -> None:
    storage.record(Plan(), Plan(), Plan(status="failed"), Plan(), Plan(status="failed"))
    command = [sys.executable, "-m", "server.cli"]
    subprocess.run([*command, "datasets", "freeze", "--name", "r1", *storage.args()],
                   check=True, capture_output=True)
    job = subprocess.run([*command, "retrain", "--dataset", "r1", "--init", "scratch",
                          "--epochs", "3", "--members", "2", "--batch-size", "32",
                          "--min-steps", "100", "--nproc", "2", *storage.args()],
                         capture_output=True, text=True, timeout=300)
    assert job.returncode == 0, job.stderr[-3000:]
    lines = job.stdout.strip().splitlines()
    assert all(line.startswith("progress ") for line in lines[:-1]), lines
    result = json.loads(lines[-1])
    metrics = result["metrics"]
    assert (metrics["processes"], metrics["backend"], metrics["device"]) == (2, "gloo", "cpu")
    first, second = metrics["parameter_digests"]
    assert first == second  # both ranks hold the same weights, bit for bit
    # 3 epochs of 118 steps in global batches of 32: 4 steps each, so the ranks did train
    assert len(metrics["final_loss"]) > 1
    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            labels = [v.label for v in list_policy_versions(tx)]
    finally:
        database.close()
    assert labels == [result["label"]] == ["task_pick_place@1"]  # rank 0 alone registered
