"""The copilot cells of `tandem eval modes`: registered, in ``all`` but not ``table1``, and
summarised per operator-hour with resets against the teleop cell of the same device."""

from __future__ import annotations

import pytest

from server.evaluation.cells import CELLS, COPILOT_CELLS, TABLE_I_CELLS, parse_cells, teleop_cell
from server.evaluation.records import EpisodeRecord
from server.evaluation.summary import per_hour_table, summarise


def _record(cell: str, seed: int, success: bool, wall_s: float, reset_s: float | None = 2.0,
            hand_grasps: int = 0) -> EpisodeRecord:
    c = CELLS[cell]
    return EpisodeRecord(task="pick_place", cell=cell, mode=c.mode, device=c.device,
                         robot="xarm7_ability", seed=seed,
                         outcome="succeeded" if success else "failed",
                         reason="task_success" if success else "operator_mark",
                         success=success, wall_s=wall_s, sim_time_s=wall_s, steps=int(wall_s * 20),
                         loop_overruns=0, target_object="cylinder_00", session_id="s",
                         assist={"hand_grasps": hand_grasps, "hand_backs": 0}, reset_s=reset_s)


def test_copilot_cells_are_registered_in_all_not_in_table1() -> None:
    assert [(CELLS[n].mode, CELLS[n].device) for n in COPILOT_CELLS] == [
        ("copilot", "vr"), ("copilot", "controller")]
    every = [c.name for c in parse_cells("all")]
    assert set(COPILOT_CELLS) <= set(every)
    assert not set(COPILOT_CELLS) & set(TABLE_I_CELLS)
    assert not set(COPILOT_CELLS) & {c.name for c in parse_cells("table1")}
    assert [c.name for c in parse_cells("copilot-controller,teleop-controller")] == [
        "copilot-controller", "teleop-controller"]
    assert teleop_cell("controller") == "teleop-controller" and teleop_cell("vr") in CELLS


def test_trajectories_per_operator_hour_count_resets_against_the_same_device() -> None:
    records = (
        [_record("teleop-controller", s, s < 5, 20.0) for s in range(10)]
        + [_record("copilot-controller", s, s < 8, 15.0, hand_grasps=1) for s in range(10)]
        + [_record("teleop-vr", s, s < 4, 20.0, reset_s=None) for s in range(10)]
    )
    rows = summarise(records, list(CELLS), ["pick_place"])
    by_cell = {r.cell: r for r in rows}
    teleop, copilot = by_cell["teleop-controller"], by_cell["copilot-controller"]
    # Every episode's wall time plus its reset, over the successes.
    assert teleop.operator_s_per_success.estimate == pytest.approx(220.0 / 5)
    assert copilot.operator_s_per_success.estimate == pytest.approx(170.0 / 8)
    per_hour = copilot.trajectories_per_operator_hour
    assert per_hour.estimate == pytest.approx(3600.0 * 8 / 170.0)
    assert per_hour.low <= per_hour.estimate <= per_hour.high
    # Without resets the collection rate is higher: resets are operator time too.
    assert copilot.successes_per_operator_hour.estimate > per_hour.estimate
    assert copilot.hand_grasps == 10 and copilot.as_dict()["hand_grasps"] == 10
    # Records from before reset times were kept give no per-hour figure, not a wrong one.
    assert by_cell["teleop-vr"].trajectories_per_operator_hour.estimate is None
    text = per_hour_table(rows)
    ratio = (3600.0 * 8 / 170.0) / (3600.0 * 5 / 220.0)
    assert "| pick_place | copilot-controller | 8/10 |" in text
    assert f"| {ratio:.2f} | 10 / 0 |" in text
    assert "| pick_place | teleop-vr | 4/10 |" in text and "| - | - | 0 / 0 |" in text
