"""Failures object by object: a policy's per-seed outcomes and a collection round's records
tallied per object, and a DAgger run's rounds side by side (`tandem eval dagger --render`)."""

from __future__ import annotations

import json
from pathlib import Path

from server.evaluation.by_object import (
    UNKNOWN_OBJECT,
    collection_by_object,
    dagger_objects_table,
    objects_table,
    policy_by_object,
)
from server.evaluation.dagger import PolicyScore, RoundResult, read_rounds
from server.evaluation.records import EpisodeRecord, RecordFile


def _record(seed: int, target: str, success: bool, corrections: int) -> EpisodeRecord:
    return EpisodeRecord(task="pick_place", cell="autonomy-expert", mode="autonomy",
                         device="controller", robot="xarm7_ability", seed=seed,
                         outcome="succeeded" if success else "failed",
                         reason="task_success" if success else "timeout", success=success,
                         wall_s=10.0, sim_time_s=10.0, steps=200, loop_overruns=0,
                         target_object=target, session_id="s",
                         autonomy={"corrections": corrections})


def test_a_policys_outcomes_tally_per_object_weakest_first() -> None:
    outcomes = [{"seed": 1, "object_id": "box_00", "success": True},
                {"seed": 2, "object_id": "hull_03", "success": False},
                {"seed": 3, "object_id": "box_00", "success": False},
                {"seed": 4, "object_id": "hull_03", "success": False},
                {"seed": 5, "success": True}]  # written before outcomes named their object
    tallies = policy_by_object(outcomes)
    assert list(tallies) == ["hull_03", "box_00", UNKNOWN_OBJECT]
    assert [str(t) for t in tallies.values()] == ["0/2", "1/2", "1/1"]


def test_a_collection_counts_the_corrected_episodes_apart() -> None:
    tallies = collection_by_object([_record(1, "hull_03", False, 1),
                                    _record(2, "hull_03", True, 2),
                                    _record(3, "hull_03", True, 0),
                                    _record(4, "box_00", True, 0)])
    assert str(tallies["hull_03"]) == "2/3 (1/2)"
    assert str(tallies["box_00"]) == "1/1"  # never corrected: no brackets


def test_the_table_puts_rounds_side_by_side_weakest_object_first() -> None:
    round_1 = collection_by_object([_record(1, "hull_03", False, 1),
                                    _record(2, "box_00", True, 0)])
    round_2 = collection_by_object([_record(3, "hull_03", True, 1)])
    start = policy_by_object([{"object_id": "hull_03", "success": False},
                              {"object_id": "sphere_00", "success": True}])
    rows = objects_table([round_1, round_2], [start, None]).splitlines()
    assert rows[0] == ("| object | round 1 collection (corrected) | round 2 collection "
                       "(corrected) | policy 0 | policy 1 |")
    assert rows[2] == "| hull_03 | 0/1 (0/1) | 1/1 (1/1) | 0/1 | – |"
    assert rows[3] == "| box_00 | 1/1 | – | – | – |"
    assert rows[4] == "| sphere_00 | – | – | 1/1 | – |"  # not collected on: last
    assert len(rows) == 5


def test_a_runs_directory_gives_its_table(tmp_path: Path) -> None:
    records = RecordFile(tmp_path / "round_1.jsonl")
    records.append(_record(1, "hull_03", False, 1))
    records.append(_record(2, "box_00", True, 0))
    results = [RoundResult(0, promoted=PolicyScore("shipped", 1, 2, [
                   {"seed": 9, "object_id": "hull_03", "success": False},
                   {"seed": 10, "object_id": "box_00", "success": True}])),
               RoundResult(1, promoted=PolicyScore("@2", 1, 2))]  # per seed not kept
    (tmp_path / "dagger.json").write_text(json.dumps([r.as_dict() for r in results]))
    results = read_rounds(tmp_path)  # the per-seed outcomes come back from dagger.json
    rows = dagger_objects_table(tmp_path, results).splitlines()
    assert rows[2] == "| hull_03 | 0/1 (0/1) | 0/1 | – |"
    assert rows[3] == "| box_00 | 1/1 | 1/1 | – |"
