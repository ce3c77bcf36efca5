"""`tandem retrain` on a small set of recorded autonomy episodes: its output contract (progress
lines, then one JSON line), the version it registers with its dataset, parent, metrics, log and
training run; fine-tuning from the current version; the too-small refusal; a killed run."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from policies.task.checkpoint import load_task_policy
from server.cli import main as tandem
from storage.db import Database, get_policy_version, list_policy_versions, list_training_runs
from storage.db.releases import promote_version
from storage.objectstore import open_object_store
from tests.storage.autonomy_recordings import Plan, Storage

SMALL = ["--epochs", "2", "--members", "2", "--batch-size", "64", "--min-steps", "100"]
PROGRESS = re.compile(r"^progress (\d+)/(\d+) \S")


def _storage(root: Path) -> Storage:
    storage = Storage(root)
    storage.record(Plan(), Plan(), Plan(status="failed"), Plan(), Plan(status="failed"))
    assert tandem(["datasets", "freeze", "--name", "r1", *storage.args()]) == 0
    return storage


def _contract(out: str) -> tuple[list[tuple[int, int]], dict[str, Any]]:
    """The progress counts and the final JSON object; every other stdout line is refused."""
    lines = [line for line in out.splitlines() if line.strip()]
    counts = []
    for line in lines[:-1]:
        match = PROGRESS.match(line)
        assert match, f"not a progress line: {line!r}"
        counts.append((int(match.group(1)), int(match.group(2))))
    return counts, json.loads(lines[-1])


def test_retrain_registers_a_version_of_the_dataset_and_prints_the_contract(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    storage = _storage(tmp_path)
    capsys.readouterr()
    code = tandem(["retrain", "--task", "pick_place", "--dataset", "r1", "--init", "scratch",
                   "--dagger-weight", "0.5", *SMALL, *storage.args()])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    counts, result = _contract(captured.out)
    assert counts[-1][0] == counts[-1][1] and all(d <= t for d, t in counts)
    assert [d for d, _ in counts] == sorted(d for d, _ in counts)
    assert {"policy_version_id", "label", "dataset_hash", "metrics"} <= set(result)
    assert result["label"] == "task_pick_place@1" and result["parent"] is None
    metrics = result["metrics"]
    assert metrics["sampling"]["mass"]["intervention"] == pytest.approx(0.5)
    assert metrics["sampling"]["with_proposal"] > 0 and metrics["config"]["losses"]["dagger"] == 0.5
    assert "retrained task_pick_place@1 from scratch" in captured.err  # the summary

    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            version = get_policy_version(tx, result["policy_version_id"])
            run, = list_training_runs(tx)
            from storage.db.datasets import resolve_dataset
            dataset = resolve_dataset(tx, "r1")
        assert version.metrics["dataset"]["hash"] == dataset.content_hash == result["dataset_hash"]
        assert version.parent_id is None and version.metrics["init"]["mode"] == "scratch"
        assert (run.status, run.produced_version_id, run.dataset_id) == (
            "succeeded", version.id, dataset.id)
        store = open_object_store(storage.store_url)
        assert "epoch 2/2" in store.get(version.metrics["log_key"]).decode()
        path = store.get_file(version.checkpoint_key, tmp_path / "v1.pt")
        ensemble, _ = load_task_policy(path, "pick_place", "xarm7_ability")
        assert ensemble.net.members == 2
    finally:
        database.close()


def test_fine_tuning_starts_from_the_promoted_version_and_names_it_parent(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    storage = _storage(tmp_path)
    capsys.readouterr()
    # nothing promoted yet: the current version is the shipped checkpoint (5 members)
    assert tandem(["retrain", "--dataset", "r1", *SMALL, *storage.args()]) == 0
    _, first = _contract(capsys.readouterr().out)
    assert first["metrics"]["init"]["from"].startswith("task_pick_place@shipped")
    assert first["parent"] == first["metrics"]["init"]["from"]
    assert first["metrics"]["config"]["net"]["members"] == 5  # the shipped network, refined
    assert tandem(["retrain", "--dataset", "r1", "--init", "scratch", *SMALL,
                   *storage.args()]) == 0
    _, second = _contract(capsys.readouterr().out)
    database = Database.open(storage.url)
    try:
        with database.transaction() as tx:  # what the gate does when @2 passes
            promote_version(tx, "task_pick_place", second["policy_version_id"], actor="test")
    finally:
        database.close()
    assert tandem(["retrain", "--dataset", "r1", "--weighting", "sirius", *SMALL,
                   *storage.args()]) == 0
    _, third = _contract(capsys.readouterr().out)
    # the promoted version (@2, from scratch with 2 members) is what the third one refined
    assert third["parent"] == second["label"] == "task_pick_place@2"
    assert third["metrics"]["config"]["net"]["members"] == 2
    assert tandem(["retrain", "--dataset", "r1", *SMALL, *storage.args()]) == 0
    _, fourth = _contract(capsys.readouterr().out)
    assert fourth["parent"] == "task_pick_place@2"  # not @3: registered is not promoted
    mass = third["metrics"]["sampling"]["mass"]
    assert mass["intervention"] == pytest.approx(0.5) and mass["pre_intervention"] < 0.05
    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            versions = {v.label: v for v in list_policy_versions(tx, kind="task_pick_place")}
        assert versions["task_pick_place@1"].parent_id is None  # the shipped file is no version
        assert versions["task_pick_place@3"].parent_id == versions["task_pick_place@2"].id
    finally:
        database.close()


def test_a_too_small_dataset_exits_2_saying_what_it_holds_and_registers_nothing(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    storage = _storage(tmp_path)
    capsys.readouterr()
    code = tandem(["retrain", "--dataset", "r1", "--min-episodes", "10", *storage.args()])
    err = capsys.readouterr().err
    assert code == 2
    assert "holds 5 episodes and 160 steps" in err and "human:correction 60" in err
    assert "at least 10 episodes and 200 steps" in err
    empty = Storage(tmp_path / "empty")
    assert tandem(["datasets", "freeze", "--name", "none", *empty.args()]) == 0
    assert tandem(["retrain", "--dataset", "none", *empty.args()]) == 2
    assert "holds 0 episodes and 0 steps" in capsys.readouterr().err
    for url in (storage.url, empty.url):
        database = Database.open(url)
        try:
            with database.read() as tx:
                assert list_policy_versions(tx) == [] and list_training_runs(tx) == []
        finally:
            database.close()


def test_an_unknown_dataset_says_where_to_look(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    storage = _storage(tmp_path)
    assert tandem(["retrain", "--dataset", "nope", *storage.args()]) == 1
    assert "tandem datasets list" in capsys.readouterr().err


def test_a_retrain_killed_mid_training_registers_nothing(tmp_path: Path) -> None:
    storage = _storage(tmp_path)
    job = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "retrain", "--dataset", "r1", "--init", "scratch",
         "--epochs", "400", "--members", "2", "--min-steps", "100", *storage.args()],
        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert job.stdout is not None
    deadline = time.monotonic() + 120
    for line in job.stdout:
        if " epoch " in line or time.monotonic() > deadline:  # training has begun
            break
    os.kill(job.pid, signal.SIGKILL)
    job.wait(30)
    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            assert list_policy_versions(tx) == []
            run, = list_training_runs(tx)
        assert run.status == "running" and run.produced_version_id is None  # for a supervisor
    finally:
        database.close()
    assert not list(open_object_store(storage.store_url).list("policies/"))


SWITCH = Plan(mode="assist-manual", runs=((2, "hold"), (30, "human"), (12, "grasp"), (6, "human")))


def test_the_switcher_retrains_beside_once_its_hand_overs_accumulate(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    storage = _storage(tmp_path)
    storage.record(SWITCH, SWITCH)
    args = ["retrain", "--dataset", "r1", "--init", "scratch", *SMALL, "--also",
            "switcher,grasp", "--switcher-min-new", "3", "--switcher-epochs", "1",
            "--switcher-max-frame-error", "1000", *storage.args()]
    capsys.readouterr()
    assert tandem(args) == 0
    _, first = _contract(capsys.readouterr().out)
    assert first["companions"]["switcher"] == {
        "skipped": "2 new assist-manual episodes with a hand-over since none was registered; "
                   "retrains from 3", "new_episodes": 2}
    assert "synthesised grasps" in first["companions"]["grasp"]["skipped"]
    storage.record(SWITCH, SWITCH)
    assert tandem(args) == 0
    _, second = _contract(capsys.readouterr().out)
    switcher = second["companions"]["switcher"]
    assert switcher["label"] == "switcher@1" and switcher["episodes"] == 4
    assert switcher["parent"] is None and switcher["evaluation"]["n_episodes"] >= 1
    database = Database.open(storage.url)
    try:
        with database.read() as tx:
            from storage.db.releases import promoted_version
            assert [v.label for v in list_policy_versions(tx, kind="switcher")] == ["switcher@1"]
            assert promoted_version(tx, "switcher") is None  # registered, not promoted
    finally:
        database.close()
    # nothing new since switcher@1: it waits for 3 more
    assert tandem(args) == 0
    _, third = _contract(capsys.readouterr().out)
    assert third["companions"]["switcher"]["new_episodes"] == 0
