"""`tandem eval autonomy` end to end, tiny: 2 seeds, the off arm and the expert corrector, a
server it starts; the printed summary against the JSONL records it wrote."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from clients.sim_operator.skill import get_skill
from protocol.control_states import AUTONOMOUS_STATES, CORRECTION_STATES
from server.evaluation.stats import wilson_interval

REPO = Path(__file__).resolve().parents[3]
EXPERT_REACTION_S = get_skill("expert").reaction_delay_s


@pytest.mark.slow
def test_a_tiny_run_prints_its_summary_and_records_every_episode(tmp_path: Path) -> None:
    results = tmp_path / "autonomy.jsonl"
    done = subprocess.run(
        [sys.executable, "-m", "server.cli", "eval", "autonomy", "--seeds", "21003-21004",
         "--correctors", "expert", "--uncertainty-threshold", "0.0988", "--time-limit", "15",
         "--concurrency", "2", "--block", "2", "--results", str(results),
         "--data-dir", str(tmp_path / "data")],
        cwd=REPO, env=os.environ.copy(), capture_output=True, text=True, timeout=400,
        check=False)
    assert done.returncode == 0, done.stdout + done.stderr
    records = [json.loads(line) for line in results.read_text().splitlines()]
    assert sorted((r["cell"], r["seed"]) for r in records) == [
        ("autonomy-expert", 21003), ("autonomy-expert", 21004),
        ("autonomy-off", 21003), ("autonomy-off", 21004)]
    for record in records:
        controls = record["autonomy"]["controls"]
        assert controls[0]["state"] == "policy:task" and controls[0]["step"] == 0
        assert record["loop_overruns"] is not None and record["steps"] > 0
        taken = [c for c in controls if c["previous_state"] in AUTONOMOUS_STATES
                 and c["state"] in CORRECTION_STATES]
        if record["cell"] == "autonomy-off":  # no detector, a watcher who never takes over
            assert taken == [] and record["autonomy"]["corrections"] == 0
        else:
            # Every take-over is corrected, unless the episode ended before the corrector could
            # react to it (a hand-over in its last second: once seen in CI, `failure:uncertain`).
            late = [c for c in taken
                    if record["sim_time_s"] - c["sim_time"] < EXPERT_REACTION_S + 1.0]
            assert len(taken) - len(late) <= record["autonomy"]["corrections"] <= len(taken), (
                [(c["trigger"], c["sim_time"]) for c in taken], record["sim_time_s"])
    lines = done.stdout.splitlines()
    for arm in ("off", "expert"):
        mine = [r for r in records if r["cell"] == f"autonomy-{arm}"]
        wins = sum(r["success"] for r in mine)
        (row,) = [line for line in lines if line.startswith(f"{arm} ")]
        interval = wilson_interval(wins, 2)
        assert row.split()[1] == "2"
        assert f"{interval.estimate:.0%} [{interval.low:.0%}, {interval.high:.0%}]" in row
        overruns = sum(r["loop_overruns"] for r in mine)
        assert row.split()[-1] == str(overruns)
    corrected = [r for r in records if r["cell"] == "autonomy-expert"
                 and any(c["previous_state"] in AUTONOMOUS_STATES
                         and c["state"] in CORRECTION_STATES
                         for c in r["autonomy"]["controls"])]
    if corrected:  # each take-over's counterfactual is the off run: checked, and said
        assert any("determinism up to the first take-over" in line for line in lines)
    assert lines[-1].startswith("0 run errors")


def test_each_arm_creates_its_sessions_with_its_autonomy_settings() -> None:
    from server.evaluation.autonomy import OFF, AutonomyEvalConfig
    from server.worker.autonomy.config import autonomy_config

    default = AutonomyEvalConfig(seeds=(21000,))
    assert default.session_settings(OFF) == {"detectors": False}
    assert default.session_settings("expert") == {}  # sessions' defaults: grasps handed over
    own = AutonomyEvalConfig(seeds=(21000,), grasp_handoff=False, uncertainty_threshold=0.5)
    assert own.session_settings(OFF) == {"grasp_handoff": False, "detectors": False}
    assert own.session_settings("expert") == {"grasp_handoff": False,
                                              "uncertainty_threshold": 0.5}
    # What a session makes of them (a wrong name or kind would be refused there).
    assert autonomy_config(own.session_settings("expert")).grasp_handoff is False
