"""`tandem backup create|restore|verify` on a small deployment: PostgreSQL + an S3 server (and
the embedded SQLite + directory default), dumped, wiped, restored and read back."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
import uuid
from collections.abc import Callable
from pathlib import Path

import numpy as np

from storage.db import (
    Database,
    create_episode,
    create_session,
    finish_episode,
    sqlite_url_for,
    upgrade_database,
)
from storage.objectstore import ObjectStore, open_object_store
from storage.recording import EpisodeRecorder
from storage.recording.synthetic import synthetic_meta, synthetic_step
from tests.fixtures.postgres import PostgresServer

ROOT = Path(__file__).resolve().parents[3]
EPISODES = 3
STEPS = 12


def _deploy(database_url: str, store: ObjectStore, scratch: Path) -> list[str]:
    """A few finished episodes with recordings in the store, and one policy checkpoint."""
    upgrade_database(database_url)
    database = Database.open(database_url)
    rng = np.random.default_rng(0)
    keys = []
    try:
        with database.transaction() as tx:
            session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="teleop")
            for _ in range(EPISODES):
                episode = create_episode(tx, session.id)
                meta = dataclasses.replace(synthetic_meta(str(episode.id), control_hz=20.0),
                                           mode="teleop")
                path = scratch / f"{episode.id}.mcap"
                with EpisodeRecorder(path, meta, fsync=False) as recorder:
                    for i in range(STEPS):
                        recorder.write(synthetic_step(i, rng, points=16, env_state=False))
                    recorder.close("succeeded")
                key = f"recordings/{session.id}/{episode.id}.mcap"
                store.put_file(key, path)
                finish_episode(tx, episode.id, status="succeeded", step_count=STEPS,
                               recording_key=key)
                keys.append(key)
        store.put_bytes("policies/grasp/0123456789abcdef.pt", b"weights")
    finally:
        database.close()
    return keys


def _tandem(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "server.cli", "backup", *args], cwd=ROOT,
                          env={**os.environ}, capture_output=True, text=True, timeout=300)


def _wipe(store: ObjectStore) -> None:
    for info in list(store.list("")):
        store.delete(info.key)


def _round_trip(database_url: str, store_url: str, fresh_database: Callable[[], str],
                tmp_path: Path) -> None:
    store = open_object_store(store_url)
    keys = _deploy(database_url, store, tmp_path)
    where = ["--database-url", database_url, "--object-store-url", store_url]
    backup = tmp_path / "backup"
    created = _tandem("create", str(backup), *where)
    assert created.returncode == 0, created.stderr
    assert f"{EPISODES + 1} objects" in created.stdout

    # Wipe the deployment: a new, empty database and an empty store.
    database_url = fresh_database()
    where[1] = database_url
    _wipe(store)
    empty = _tandem("verify", *where)  # nothing is there to read back
    assert empty.returncode == 1 and "verify failed" in empty.stderr, empty.stderr

    restored = _tandem("restore", str(backup), *where)
    assert restored.returncode == 0, restored.stdout + restored.stderr
    assert (f"verify: ok: {EPISODES} episodes, {EPISODES} recordings read back, "
            f"{EPISODES * STEPS} steps") in restored.stdout
    assert store.get("policies/grasp/0123456789abcdef.pt") == b"weights"

    # Verification is a real check: a recording gone after the restore is reported.
    store.delete(keys[0])
    broken = _tandem("verify", *where)
    assert broken.returncode == 1 and f"{keys[0]} is not stored" in broken.stdout


def test_postgres_and_s3_round_trip(postgres_server: PostgresServer, s3_endpoint: str,
                                    tmp_path: Path) -> None:
    bucket = f"tandem-{uuid.uuid4().hex[:10]}"
    store_url = f"s3://{bucket}/lab?endpoint_url={s3_endpoint}&create_bucket=true"
    urls = [postgres_server.create_database()]

    def fresh() -> str:
        urls.append(postgres_server.create_database())
        return urls[-1]

    try:
        _round_trip(urls[0], store_url, fresh, tmp_path)
    finally:
        for url in urls:
            postgres_server.drop_database(url)


def test_embedded_default_round_trip(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()

    def fresh() -> str:
        (data / "tandem.db").unlink()
        return sqlite_url_for(data)

    _round_trip(sqlite_url_for(data), str(data / "objects"), fresh, tmp_path)


def test_a_damaged_backup_is_refused_before_anything_is_overwritten(tmp_path: Path) -> None:
    data = tmp_path / "data"
    data.mkdir()
    url, store_url = sqlite_url_for(data), str(data / "objects")
    keys = _deploy(url, open_object_store(store_url), tmp_path)
    backup = tmp_path / "backup"
    assert _tandem("create", str(backup), "--database-url", url,
                   "--object-store-url", store_url).returncode == 0
    (backup / "objects" / keys[1]).write_bytes(b"not the recording")
    result = _tandem("restore", str(backup), "--database-url", url, "--object-store-url",
                     store_url)
    assert result.returncode == 1 and f"backup object {keys[1]} is missing or damaged" \
        in result.stderr
    assert _tandem("verify", "--database-url", url, "--object-store-url",
                   store_url).returncode == 0  # the deployment is as it was


def test_backing_up_into_a_used_directory_is_refused(tmp_path: Path) -> None:
    (tmp_path / "backup").mkdir()
    (tmp_path / "backup" / "something").write_text("x")
    result = _tandem("create", str(tmp_path / "backup"), "--database-url",
                     sqlite_url_for(tmp_path), "--object-store-url", str(tmp_path / "objects"))
    assert result.returncode == 1 and "is not empty" in result.stderr
