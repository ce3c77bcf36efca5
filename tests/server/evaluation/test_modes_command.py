"""`tandem eval modes` end to end, tiny: 1 task, 2 cells, 2 episodes, a server it starts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "server.cli", "eval", "modes", *args],
                          cwd=REPO, env=os.environ.copy(), capture_output=True, text=True,
                          timeout=400, check=False)


@pytest.mark.slow
def test_smoke_run_records_every_episode_and_resumes(tmp_path: Path) -> None:
    results = tmp_path / "modes.jsonl"
    common = ("--tasks", "pick_place", "--cells", "teleop-vr,assist-manual-vr",
              "--episodes", "2", "--seed", "5", "--results", str(results), "--json",
              "--object-split", "held_out")
    done = _run(*common, "--concurrency", "2", "--patience", "25",
                "--data-dir", str(tmp_path / "data"))
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["object_set"] == "held_out" and report["robot"] == "xarm7_ability"
    habits = report["habits"]  # every habit field, so the run can be reproduced
    assert {k: habits[k] for k in ("press_at", "preshape_on_reach", "neural_hold_at",
                                   "press_lead_s")} == {
        "press_at": "object", "preshape_on_reach": False, "neural_hold_at": "object",
        "press_lead_s": 0.0}
    assert habits["switch_wait_s"] > 0 and habits["hover_clearance_m"] >= 0
    # Every session drew its targets from the held-out split it was created with.
    from sim.objects.catalog import get_object

    targets = [json.loads(line)["target_object"] for line in results.read_text().splitlines()]
    assert len(targets) == 4 and {get_object(t).split for t in targets} == {"held_out"}
    rows = {row["cell"]: row for row in report["rows"]}
    assert set(rows) == {"teleop-vr", "assist-manual-vr"}
    for row in rows.values():
        assert row["episodes"] == 2
        rate = row["success_rate"]
        assert 0.0 <= rate["low"] <= rate["estimate"] <= rate["high"] <= 1.0
    assert rows["teleop-vr"]["time_ratio_to_teleop"]["estimate"] == 1.0
    assert rows["assist-manual-vr"]["policy_grasps"] >= 1  # the operator did hand over
    assert "| pick_place | assist-manual-vr | 2 |" in report["table_markdown"]
    # Progress on stderr, one line per episode; every episode in the JSONL, paired seeds.
    assert done.stderr.count("] pick_place ") == 4
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    assert sorted((r["cell"], r["seed"]) for r in lines) == [
        ("assist-manual-vr", 5), ("assist-manual-vr", 6), ("teleop-vr", 5), ("teleop-vr", 6)]
    assert all(r["wall_s"] <= 25 + 20 for r in lines)  # patience bounds an episode
    assert len({r["target_object"] for r in lines if r["seed"] == 5}) == 1

    again = _run(*common, "--resume")
    assert again.returncode == 0, again.stderr
    assert "0 episodes to play (4 already in" in again.stderr
    assert json.loads(again.stdout)["episodes_recorded"] == 4


def test_a_results_file_is_not_overwritten(tmp_path: Path) -> None:
    results = tmp_path / "modes.jsonl"
    results.write_text("{}\n")
    done = _run("--episodes", "1", "--results", str(results))
    assert done.returncode == 1 and "--resume" in done.stderr
    assert results.read_text() == "{}\n"


def test_an_unknown_press_point_is_refused() -> None:
    done = _run("--press-at", "elbow")
    assert done.returncode == 2 and "--press-at" in done.stderr


def test_an_unknown_hold_point_is_refused() -> None:
    from server.evaluation.harness import ModesEvalConfig

    assert ModesEvalConfig().habits.neural_hold_at == "object"
    assert ModesEvalConfig().habits.press_at == "object"
    done = _run("--neural-hold-at", "elbow")
    assert done.returncode == 2 and "--neural-hold-at" in done.stderr


def test_a_negative_press_lead_is_refused(tmp_path: Path) -> None:
    results = tmp_path / "modes.jsonl"
    done = _run("--press-lead", "-0.2", "--results", str(results))
    assert done.returncode == 1 and "press_lead_s must be >= 0" in done.stderr
    assert not results.exists()


@pytest.mark.parametrize("bad", [{"episodes": 0}, {"first_seed": -1}, {"tasks": ()}, {"cells": ()},
                                 {"concurrency": 0}, {"patience_s": 0.0}, {"object_split": "all"}])
def test_a_config_that_plays_nothing_is_refused(bad: dict) -> None:
    from server.evaluation.errors import EvaluationError
    from server.evaluation.harness import ModesEvalConfig

    with pytest.raises(EvaluationError):
        ModesEvalConfig(**bad)
