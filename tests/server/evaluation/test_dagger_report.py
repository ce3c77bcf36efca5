"""The DAgger demonstration's report: a run's ``dagger.json`` read back into rounds (an older
run's uniform arm included), its table (one row per round: success with its interval, the
comparison arm, the gate's paired figures, the collection, the dataset) and its plot, and
`tandem eval dagger --render` on a run's directory."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from server.evaluation.dagger import (
    DaggerConfig,
    PolicyScore,
    RoundResult,
    dagger_table,
    plot_rounds,
    read_rounds,
)
from server.evaluation.errors import EvaluationError

ROOT = Path(__file__).resolve().parents[3]


def _rounds() -> list[RoundResult]:
    gate = {"candidate": {"label": "task_pick_place@2", "successes": 26, "episodes": 50},
            "incumbent": {"label": "task_pick_place@shipped+ab", "successes": 23,
                          "episodes": 50}}
    return [
        RoundResult(0, promoted=PolicyScore("task_pick_place@shipped+ab", 34, 50)),
        RoundResult(1, collected={"episodes": 60, "successes": 48, "human_step_share": 0.408,
                                  "interventions_per_episode": {"estimate": 0.7},
                                  "operator_s_per_episode": 6.0},
                    dataset={"content_hash": "bbcdb55fbad7c888", "episodes": 119},
                    job={"promoted": True, "gate": gate},
                    promoted=PolicyScore("task_pick_place@2", 37, 50),
                    arm=PolicyScore("task_pick_place@1", 30, 50), weighting="iwr",
                    arm_weighting="uniform"),
        RoundResult(2, job={"promoted": False, "gate": {**gate, "candidate": {
                        "label": "task_pick_place@4", "successes": 20, "episodes": 50}}},
                    promoted=PolicyScore("task_pick_place@2", 37, 50),
                    candidate=PolicyScore("task_pick_place@4", 33, 50)),
    ]


def test_a_run_reads_back_into_the_same_table(tmp_path: Path) -> None:
    rounds = _rounds()
    (tmp_path / "dagger.json").write_text(json.dumps([r.as_dict() for r in rounds]))
    again = read_rounds(tmp_path)
    assert dagger_table(again) == dagger_table(rounds)
    rows = dagger_table(rounds).splitlines()
    assert len(rows) == 2 + 3
    assert "**34/50 = 68 % [54, 79]**" in rows[2]
    assert ("| 1 | task_pick_place@2 | **37/50 = 74 % [60, 84]** | – | uniform: 30/50 = 60 % "
            "[46, 72] | "
            "task_pick_place@2 26/50 vs task_pick_place@shipped+ab 23/50: promoted | "
            "48/60 / 40.8 % / 0.70 / 6.0 s | 119, `bbcdb55fbad7` |") == rows[3]
    assert "33/50 = 66 %" in rows[4] and "task_pick_place@4 20/50" in rows[4]
    assert rows[4].count("refused") == 1
    plot = plot_rounds(again, tmp_path / "rounds.png")
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_run_written_when_the_arm_was_always_uniform_reads_its_arm_as_uniform(
        tmp_path: Path) -> None:
    rows = [r.as_dict() for r in _rounds()]
    for row in rows:
        row["uniform"] = row.pop("arm")
        del row["weighting"], row["arm_weighting"]
    (tmp_path / "dagger.json").write_text(json.dumps(rows))
    again = read_rounds(tmp_path)
    assert again[1].arm == _rounds()[1].arm and again[1].arm_weighting == "uniform"
    assert again[2].arm is None and again[2].arm_weighting is None
    assert again[1].weighting is None  # not kept then: the plot says "promoted" alone
    assert "| uniform: 30/50 = 60 % [46, 72] |" in dagger_table(again)


def test_the_comparison_arm_is_never_the_runs_own_weighting(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match="comparison arm's weighting .iwr. is the run's"):
        DaggerConfig(out_dir=tmp_path, weighting="iwr", compare="iwr")
    assert DaggerConfig(out_dir=tmp_path, weighting="uniform", compare="iwr").compare == "iwr"
    assert DaggerConfig(out_dir=tmp_path, weighting="iwr", compare=None).compare is None


def test_a_missing_or_broken_run_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(EvaluationError, match="no .*dagger.json: run `tandem eval dagger"):
        read_rounds(tmp_path)
    (tmp_path / "dagger.json").write_text("{not json")
    with pytest.raises(EvaluationError, match="is not JSON"):
        read_rounds(tmp_path)


def test_render_prints_the_table_of_a_run_without_running_it(tmp_path: Path) -> None:
    (tmp_path / "dagger.json").write_text(json.dumps([r.as_dict() for r in _rounds()]))
    command = [sys.executable, "-m", "server.cli", "eval", "dagger", "--render", "--out",
               str(tmp_path)]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert dagger_table(_rounds()) in done.stdout and "rounds: 2" in done.stdout
    assert "by object, weakest collection first" in done.stdout
    assert (tmp_path / "dagger.png").is_file()
    missing = subprocess.run([*command[:-1], str(tmp_path / "none")], cwd=ROOT,
                             capture_output=True, text=True, timeout=300)
    assert missing.returncode == 2 and "no " in missing.stdout


def test_the_command_refuses_a_comparison_arm_with_the_runs_own_weighting(
        tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "server.cli", "eval", "dagger", "--weighting",
                           "uniform", "--compare", "uniform", "--out", str(tmp_path / "run")],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "is the run's own" in done.stdout, done.stdout
    assert not (tmp_path / "run").exists()  # refused before anything started
