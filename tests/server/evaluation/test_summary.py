from __future__ import annotations

from dataclasses import replace

import pytest

from server.evaluation.cells import CELLS
from server.evaluation.harness import ModesEvalConfig, plan_jobs
from server.evaluation.records import EpisodeRecord
from server.evaluation.summary import summarise, table


def _record(cell: str, seed: int, success: bool, wall_s: float) -> EpisodeRecord:
    c = CELLS[cell]
    return EpisodeRecord(task="pick_place", cell=cell, mode=c.mode, device=c.device,
                         robot="xarm7_ability", seed=seed,
                         outcome="succeeded" if success else "failed",
                         reason="task_success" if success else "operator_mark",
                         success=success, wall_s=wall_s, sim_time_s=wall_s, steps=int(wall_s * 20),
                         loop_overruns=1 if seed == 0 else 0, target_object="cylinder_00",
                         session_id="s", assist={"policy_grasps": 1, "policy_lifts": int(success)})


def test_rows_ratios_and_target() -> None:
    records = (
        [_record("teleop-vr", s, s < 6, 30.0 + s) for s in range(10)]
        + [_record("assist-manual-vr", s, s < 8, 12.0 + s) for s in range(10)]
        + [_record("assist-neural-vr", s, s < 3, 40.0) for s in range(10)]
    )
    rows = summarise(records, list(CELLS), ["pick_place", "stack"])
    assert [r.cell for r in rows] == ["teleop-vr", "assist-manual-vr", "assist-neural-vr"]
    teleop, manual, neural = rows
    assert (teleop.successes, teleop.episodes) == (6, 10)
    assert teleop.time_to_success_s.estimate == pytest.approx(32.5)
    assert manual.ratio_to_baseline.estimate == pytest.approx(15.5 / 32.5)
    assert manual.paired_seeds == 6  # seeds 0-5: solved in both cells
    assert manual.paired_ratio.estimate == pytest.approx(14.5 / 32.5)
    assert manual.paired_ratio.low <= manual.paired_ratio.estimate <= manual.paired_ratio.high
    assert manual.target_met is True  # 52 % faster at 80 % >= 60 % success
    assert neural.target_met is False and teleop.target_met is None
    assert teleop.overruns == 1 and teleop.episodes_with_overruns == 1
    assert manual.policy_lifts == 8 and teleop.failure_reasons == {"failed:operator_mark": 4}
    # Collection cost: every episode's time over the successes (teleop: 345 s / 6).
    assert teleop.collection_s_per_success.estimate == pytest.approx(345.0 / 6)
    assert manual.collection_s_per_success.estimate == pytest.approx(165.0 / 8)
    per = manual.collection_s_per_success
    assert per.low <= per.estimate <= per.high
    text = table(rows)
    assert "| pick_place | assist-manual-vr | 10 | 8/10 = 80% [" in text
    assert "collection s / success" in text and "| 21 [" in text
    # Its inverse is the collection rate: 8 successes in 165 s of operator time.
    rate = manual.successes_per_operator_hour
    assert rate.estimate == pytest.approx(3600.0 * 8 / 165.0)
    assert rate.low == pytest.approx(3600.0 / per.high) and rate.high == pytest.approx(
        3600.0 / per.low)
    assert "successes / operator-hour" in text and f"| {rate.estimate:.0f} [" in text
    assert manual.as_dict()["successes_per_operator_hour"]["estimate"] == rate.estimate


def test_no_success_has_no_collection_cost() -> None:
    rows = summarise([_record("teleop-vr", s, False, 60.0) for s in range(3)], list(CELLS),
                     ["pick_place"])
    assert rows[0].collection_s_per_success.estimate is None
    assert rows[0].successes_per_operator_hour.estimate is None


def test_jobs_interleave_cells_and_skip_what_is_done() -> None:
    config = ModesEvalConfig(tasks=("pick_place",), cells=(CELLS["teleop-vr"],
                                                           CELLS["assist-manual-vr"]),
                             episodes=6, block=3)
    jobs = plan_jobs(config, set())
    assert [(j.cell.name, j.seeds) for j in jobs] == [
        ("teleop-vr", (0, 1, 2)), ("assist-manual-vr", (0, 1, 2)),
        ("teleop-vr", (3, 4, 5)), ("assist-manual-vr", (3, 4, 5))]
    done = {("pick_place", "teleop-vr", s) for s in (0, 1, 2, 4)}
    left = plan_jobs(replace(config), done)
    assert [(j.cell.name, j.seeds) for j in left] == [
        ("teleop-vr", (3,)), ("assist-manual-vr", (0, 1, 2)), ("teleop-vr", (5,)),
        ("assist-manual-vr", (3, 4, 5))]
