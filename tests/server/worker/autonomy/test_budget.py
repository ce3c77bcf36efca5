"""The uncertainty threshold of an intervention budget, stored with the checkpoint by
`tandem autonomy threshold`, is the one an autonomy session runs when its config names none."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main as tandem
from server.worker.autonomy.config import DEFAULT_UNCERTAINTY_THRESHOLD
from server.worker.autonomy.loading import load_task_policy
from sim.workcell import Workcell
from tests.server.worker.autonomy.session import autonomy_session


def test_the_command_stores_the_budget_threshold_and_sessions_use_it(
        pick_place: Workcell, task_checkpoint: Path, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "with_threshold.pt"
    assert tandem(["autonomy", "threshold", "--checkpoint", str(task_checkpoint), "--budget",
                   "0.25", "--seeds", "1", "--first-seed", "3", "--max-steps", "40",
                   "--out", str(out)]) == 0
    report = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert report["steps"] == 40 and report["budget"] == 0.25
    loaded = load_task_policy("autonomy", "pick_place", "xarm7_ability", str(out))
    assert loaded.threshold == pytest.approx(report["uncertainty_threshold"])
    assert load_task_policy("autonomy", "pick_place", "xarm7_ability",
                            str(task_checkpoint)).threshold is None
    # A session without a threshold of its own runs the checkpoint's, else the default.
    session = autonomy_session(pick_place, out, uncertainty_threshold=None)
    assert session.mode.detectors.uncertainty.threshold == pytest.approx(loaded.threshold)
    plain = autonomy_session(pick_place, task_checkpoint, uncertainty_threshold=None)
    assert plain.mode.detectors.uncertainty.threshold == DEFAULT_UNCERTAINTY_THRESHOLD
