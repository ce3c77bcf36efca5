from __future__ import annotations

import json
from pathlib import Path

import pytest

from clients.sim_operator.episode import EpisodeResult
from clients.sim_operator.plans import PlanReport
from server.evaluation.cells import CELLS
from server.evaluation.errors import EvaluationError
from server.evaluation.records import EpisodeRecord, RecordFile


def _result(seed: int, outcome: str = "succeeded") -> EpisodeResult:
    plan = PlanReport(grasp_attempts=2, grasp_requests=1, policy_grasps=1, policy_lifts=1)
    plan.policy_failures.append("failure:not_lifted")
    return EpisodeResult(episode=0, seed=seed, outcome=outcome, reason="task_success",
                         wall_s=12.3456, steps=250, plan_runs=1, plan=plan, sim_time_s=12.5,
                         loop_overruns=2, mode="assist-manual", target_object="cylinder_00")


def test_a_record_round_trips_through_the_file(tmp_path: Path) -> None:
    file = RecordFile(tmp_path / "r.jsonl")
    record = EpisodeRecord.from_result("pick_place", CELLS["assist-manual-vr"], "xarm7_ability",
                                       "s1", _result(5), expected_seed=5)
    file.append(record)
    file.append_run_error("pick_place", "teleop-vr", (6, 7), "ConnectError: refused")
    records, errors = file.load()
    assert records == [record]
    assert record.key == ("pick_place", "assist-manual-vr", 5)
    assert record.assist["policy_failures"] == ["failure:not_lifted"]
    assert record.wall_s == 12.346 and record.device == "vr"
    assert errors[0]["seeds"] == [6, 7]


def test_a_torn_line_is_skipped_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    file = RecordFile(path)
    record = EpisodeRecord.from_result("stack", CELLS["teleop-vr"], None, None,
                                       _result(1, "failed"), expected_seed=1)
    file.append(record)
    with open(path, "a") as handle:
        handle.write('{"task": "stack", "cel')  # a kill in the middle of a write...
    file.append(record)  # ...and a resumed run appending after it
    records, _ = file.load()
    assert len(records) == 2 and file.torn_lines == 1


def test_foreign_lines_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(json.dumps({"task": "x"}) + "\n")
    with pytest.raises(EvaluationError):
        RecordFile(path).load()
