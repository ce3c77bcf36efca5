"""`tandem eval modes` end to end, tiny: 1 task, 2 cells, 2 episodes, a server it starts."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

from server.evaluation.stats import wilson_interval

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
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    # Each row counts exactly the episodes its cell wrote to the JSONL.
    for cell, row in rows.items():
        mine = [r for r in lines if r["cell"] == cell]
        wins = [r for r in mine if r["success"]]
        assert row["episodes"] == len(mine) == 2
        assert row["successes"] == len(wins)
        assert row["success_rate"] == wilson_interval(len(wins), 2).as_dict()
        expected_time = sum(r["wall_s"] for r in wins) / len(wins) if wins else None
        assert row["time_to_success_s"]["estimate"] == pytest.approx(expected_time)
        for key in ("policy_grasps", "policy_lifts", "switcher_handovers", "self_grasps"):
            assert row[key] == sum(r["assist"][key] for r in mine), (cell, key)
        assert row["failure_reasons"] == dict(
            Counter(f"{r['outcome']}:{r['reason']}" for r in mine if not r["success"]))
    assert rows["teleop-vr"]["time_ratio_to_teleop"]["estimate"] == 1.0
    teleop_wins = [r["wall_s"] for r in lines if r["cell"] == "teleop-vr" and r["success"]]
    manual_wins = [r["wall_s"] for r in lines if r["cell"] == "assist-manual-vr" and r["success"]]
    if teleop_wins and manual_wins:
        assert rows["assist-manual-vr"]["time_ratio_to_teleop"]["estimate"] == pytest.approx(
            (sum(manual_wins) / len(manual_wins)) / (sum(teleop_wins) / len(teleop_wins)))
    # The teleop operator never hands over; the assist-manual one pressed in every episode and
    # the server handed the robot to the policy each time. The policy lifted in at least one of
    # the two: on held-out objects from the press over the object Table II lifts 96.3 %, and
    # 2 (0.963 - 2 * 0.13) = 1.4 -> 1 (the held-out cell of docs/benchmarks-history.md, "A first
    # look at held-out objects": 10 lifts in 10 episodes).
    for r in lines:
        if r["cell"] == "teleop-vr":
            assert r["assist"]["grasp_requests"] == r["assist"]["policy_grasps"] == 0, r
        else:
            assert r["assist"]["grasp_requests"] >= 1 and r["assist"]["policy_grasps"] >= 1, r
    assert sum(1 for r in lines if r["cell"] == "assist-manual-vr"
               and r["assist"]["policy_lifts"] >= 1) >= 1, lines
    manual = rows["assist-manual-vr"]
    assert (f"| pick_place | assist-manual-vr | 2 | {manual['successes']}/2 = "
            in report["table_markdown"])
    # Progress on stderr, one line per episode; every episode in the JSONL, paired seeds.
    assert done.stderr.count("] pick_place ") == 4
    assert sorted((r["cell"], r["seed"]) for r in lines) == [
        ("assist-manual-vr", 5), ("assist-manual-vr", 6), ("teleop-vr", 5), ("teleop-vr", 6)]
    assert all(r["wall_s"] <= 25 + 20 for r in lines)  # patience bounds an episode
    assert len({r["target_object"] for r in lines if r["seed"] == 5}) == 1

    again = _run(*common, "--resume")
    assert again.returncode == 0, again.stderr
    assert "0 episodes to play (4 already in" in again.stderr
    assert json.loads(again.stdout)["episodes_recorded"] == 4


def _known_record(cell: str, seed: int, success: bool, wall_s: float, **assist: int):
    from server.evaluation.cells import CELLS
    from server.evaluation.records import EpisodeRecord

    c = CELLS[cell]
    return EpisodeRecord(
        task="pick_place", cell=cell, mode=c.mode, device=c.device, robot="xarm7_ability",
        seed=seed, outcome="succeeded" if success else "failed",
        reason="task_success" if success else "operator_gave_up", success=success,
        wall_s=wall_s, sim_time_s=wall_s, steps=int(wall_s * 20), loop_overruns=0,
        target_object="cylinder_00", session_id=f"s-{cell}",
        assist={"grasp_requests": 0, "policy_grasps": 0, "switcher_handovers": 0,
                "policy_lifts": 0, "policy_failures": [], "self_grasps": 0, **assist})


def test_the_report_counts_known_records(tmp_path: Path) -> None:
    """Every figure of the report, from a results file of known episodes (``--resume`` with
    nothing left to play: no server is started)."""
    from server.evaluation.records import RecordFile

    results = RecordFile(tmp_path / "modes.jsonl")
    for record in (
        _known_record("teleop-vr", 0, True, 20.0),
        _known_record("teleop-vr", 1, True, 30.0),
        _known_record("teleop-vr", 2, False, 60.0),
        _known_record("assist-manual-vr", 0, True, 10.0, grasp_requests=1, policy_grasps=1,
                      policy_lifts=1),
        _known_record("assist-manual-vr", 1, True, 14.0, grasp_requests=2, policy_grasps=2,
                      policy_lifts=1),
        _known_record("assist-manual-vr", 2, True, 12.0, grasp_requests=1, policy_grasps=1,
                      policy_lifts=1),
        _known_record("assist-neural-vr", 0, True, 15.0, policy_grasps=1, switcher_handovers=1,
                      policy_lifts=1),
        _known_record("assist-neural-vr", 1, False, 60.0, self_grasps=2),
        _known_record("assist-neural-vr", 2, True, 25.0, policy_grasps=1, switcher_handovers=1,
                      self_grasps=1),
    ):
        results.append(record)
    args = ("--tasks", "pick_place", "--cells", "teleop-vr,assist-manual-vr,assist-neural-vr",
            "--episodes", "3", "--seed", "0", "--results", str(results.path), "--resume")
    done = _run(*args, "--json")
    assert done.returncode == 0, done.stderr
    assert "0 episodes to play (9 already in" in done.stderr
    report = json.loads(done.stdout)
    assert report["server"] == "(none started: nothing to play)"
    assert report["episodes_recorded"] == 9 and report["run_errors"] == []
    rows = {row["cell"]: row for row in report["rows"]}
    assert list(rows) == ["teleop-vr", "assist-manual-vr", "assist-neural-vr"]
    teleop, manual, neural = rows.values()
    assert [(r["episodes"], r["successes"]) for r in rows.values()] == [(3, 2), (3, 3), (3, 2)]
    # Wilson 95 % intervals of 2/3 and 3/3.
    assert teleop["success_rate"] == pytest.approx(
        {"estimate": 2 / 3, "low": 0.2077, "high": 0.9385}, abs=5e-4)
    assert manual["success_rate"] == pytest.approx(
        {"estimate": 1.0, "low": 0.4385, "high": 1.0}, abs=5e-4)
    # Mean times over the successes, and their ratio to teleop's 25 s.
    assert teleop["time_to_success_s"]["estimate"] == pytest.approx(25.0)
    assert manual["time_to_success_s"]["estimate"] == pytest.approx(12.0)
    assert neural["time_to_success_s"]["estimate"] == pytest.approx(20.0)
    assert teleop["time_ratio_to_teleop"]["estimate"] == 1.0
    assert manual["time_ratio_to_teleop"]["estimate"] == pytest.approx(12.0 / 25.0)
    assert neural["time_ratio_to_teleop"]["estimate"] == pytest.approx(20.0 / 25.0)
    # Paired: the seeds teleop solved too (0 and 1; the neural cell solved only 0 of them).
    assert (manual["paired_seeds"], neural["paired_seeds"]) == (2, 1)
    assert manual["paired_time_ratio_to_teleop"]["estimate"] == pytest.approx(24.0 / 50.0)
    assert neural["paired_time_ratio_to_teleop"]["estimate"] == pytest.approx(15.0 / 20.0)
    # Collection: all the operator's time over the successes, and its inverse per hour.
    assert teleop["collection_s_per_success"]["estimate"] == pytest.approx(110.0 / 2)
    assert manual["collection_s_per_success"]["estimate"] == pytest.approx(36.0 / 3)
    assert neural["collection_s_per_success"]["estimate"] == pytest.approx(100.0 / 2)
    assert manual["successes_per_operator_hour"]["estimate"] == pytest.approx(300.0)
    # The target: <= 0.6 of teleop's time at a success rate >= teleop's.
    assert (teleop["target_met"], manual["target_met"], neural["target_met"]) == (
        None, True, False)
    # Who grasped, summed over the cell's episodes.
    assert [(r["policy_grasps"], r["policy_lifts"], r["switcher_handovers"], r["self_grasps"])
            for r in rows.values()] == [(0, 0, 0, 0), (4, 3, 0, 0), (2, 1, 2, 3)]
    assert teleop["failure_reasons"] == {"failed:operator_gave_up": 1}
    assert neural["failure_reasons"] == {"failed:operator_gave_up": 1}
    assert manual["failure_reasons"] == {}
    assert "| pick_place | assist-manual-vr | 3 | 3/3 = 100% [44, 100] | 12.0 [" in \
        report["table_markdown"]
    assert "| 4 / 3 / 0 | 0 |" in report["table_markdown"]

    text = _run(*args)
    assert text.returncode == 0, text.stderr
    assert "pick_place assist-manual-vr: met" in text.stdout
    assert "pick_place assist-neural-vr: not met" in text.stdout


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
