"""`tandem train policy` and `tandem eval policy` end to end, on tiny data and few seeds."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from server.cli import main as tandem
from tests.policies.task.tiny_data import record_tiny_storage


def test_train_policy_reads_storage_trains_both_networks_and_registers_one(
        tmp_path: Path, capsys) -> None:
    url, store = record_tiny_storage(tmp_path, episodes=3)
    out = tmp_path / "task.pt"
    code = tandem(["train", "policy", "--task", "pick_place", "--epochs", "2", "--members", "2",
                   "--ablation", "--no-loss", "direction,aux_pose", "--out", str(out), "--json",
                   "--database-url", url, "--object-store-url", str(store)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["path"] == str(out) and out.is_file()
    assert summary["registered"]["label"] == "task_pick_place@1"
    assert summary["demonstrations"] == 3 and summary["data"]["source"] == "storage"
    assert summary["plain"]["path"] == str(tmp_path / "task_plain.pt")
    assert summary["training"]["config"]["losses"]["direction"] == 0.0
    assert "[policy] epoch 2/2" in captured.err  # progress on stderr with --json


def test_train_policy_on_an_empty_storage_says_how_to_record_episodes(tmp_path: Path,
                                                                      capsys) -> None:
    url, store = record_tiny_storage(tmp_path, episodes=0)
    code = tandem(["train", "policy", "--database-url", url, "--object-store-url", str(store),
                   "--no-register", "--out", str(tmp_path / "x.pt")])
    err = capsys.readouterr().err
    assert code == 1 and "no successful" in err and "tandem eval modes" in err
    assert "--data sim" in err


def test_eval_policy_names_a_missing_checkpoint_and_how_to_make_it(tmp_path: Path,
                                                                   capsys) -> None:
    missing = tmp_path / "task.pt"
    code = tandem(["eval", "policy", "--checkpoint", str(missing), "--seeds", "1"])
    err = capsys.readouterr().err
    assert code == 1 and str(missing) in err and "tandem train policy --task pick_place" in err


@pytest.mark.slow
def test_eval_policy_runs_the_shipped_policy_on_two_seeds(capsys) -> None:
    code = tandem(["eval", "policy", "--seeds", "22000-22001", "--max-steps", "60", "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    report = json.loads(captured.out)
    row = report["rows"][0]
    assert report["seeds"] == [22000, 22001] and row["episodes"] == 2
    assert set(row["success_rate"]) == {"estimate", "low", "high"}
    assert row["uncertainty"]["failures"] + row["uncertainty"]["successes"] == 2
    assert all(e["steps"] <= 60 for e in report["episodes"][0])
    objects = {e["object_id"] for e in report["episodes"][0]}
    assert set(row["by_object"]) == objects
    assert sum(t["episodes"] for t in row["by_object"].values()) == 2
    assert sum(t["successes"] for t in row["by_object"].values()) == row["successes"]


@pytest.mark.slow
def test_eval_policy_with_the_grasp_handoff_counts_what_the_grasp_policy_did(capsys) -> None:
    code = tandem(["eval", "policy", "--seeds", "21013", "--grasp-handoff"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "grasp_started" in captured.out  # the progress line names the hand-over's events
    summary = (r"grasp hand-overs \(grasp\S+\): 1 started, 1 lifted, 1 released; "
               r"failed: none; 1/1 episodes with a lift succeeded")
    assert re.search(summary, captured.out), captured.out
    missing = tandem(["eval", "policy", "--seeds", "21013", "--grasp-handoff",
                      "--grasp-checkpoint", "/nonexistent/grasp.pt"])
    assert missing == 1 and "/nonexistent/grasp.pt" in capsys.readouterr().err


@pytest.mark.slow
def test_train_policy_on_scripted_demonstrations(tmp_path: Path, capsys) -> None:
    out = tmp_path / "sim.pt"
    code = tandem(["train", "policy", "--data", "sim", "--episodes", "2", "--sim-seed", "1",
                   "--epochs", "1", "--members", "2", "--no-register", "--out", str(out)])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "scripted attempts 2/2: 2 succeeded" in captured.out and out.is_file()
    assert "task policy training (pick_place, xarm7_ability)" in captured.out


def test_seeds_read_back_as_they_are_written() -> None:
    from server.commands.task_policy import _seeds, seeds_text

    seeds = _seeds("22000-22049,23000-23049,7,9")
    assert len(seeds) == 102
    assert seeds_text(seeds) == "22000-22049,23000-23049,7,9"
    assert _seeds(seeds_text(seeds)) == seeds
    assert seeds_text([5]) == "5" and seeds_text([]) == ""
