"""`tandem eval autonomy`'s figures from records: steps per source from the control changes,
interventions, and a trigger's precision against the off run of the same seed (first take-overs
only)."""

from __future__ import annotations

from typing import Any

import pytest

from server.evaluation.autonomy import OFF, arm_cell
from server.evaluation.autonomy_summary import steps_by_source, summarise_autonomy
from server.evaluation.records import EpisodeRecord


def _change(state: str, previous: str, trigger: str, step: int) -> dict[str, Any]:
    return {"source": state, "trigger": trigger, "state": state, "previous_state": previous,
            "sim_time": step / 20, "step": step}


def _record(arm: str, seed: int, success: bool, steps: int,
            controls: list[dict[str, Any]]) -> EpisodeRecord:
    cell = arm_cell(arm, "controller")
    return EpisodeRecord(
        task="pick_place", cell=cell.name, mode=cell.mode, device=cell.device,
        robot="xarm7_ability", seed=seed, outcome="succeeded" if success else "failed",
        reason=None, success=success, wall_s=1.0, sim_time_s=steps / 20, steps=steps,
        loop_overruns=2, target_object=None, session_id="s",
        autonomy={"episode": 0, "controls": controls, "own_takeovers": [], "corrections": 0,
                  "hand_backs": 0})


START = _change("policy:task", "hold", "manual", 0)


def test_steps_by_source_follow_the_changes_to_the_episode_end() -> None:
    record = _record("expert", 1, True, 100, [
        START, _change("human:correction", "policy:task", "failure:uncertain", 30),
        _change("policy:task", "human:correction", "manual", 70)])
    assert steps_by_source(record) == {"policy:task": 60, "human:correction": 40}


def test_precision_counts_first_take_overs_against_the_off_run() -> None:
    dropped = "failure:object_dropped"
    records = [
        _record(OFF, 1, False, 600, [START]), _record(OFF, 2, True, 200, [START]),
        _record(OFF, 3, False, 600, [START]),
        # Seed 1: a drop first (the off run failed: precise), then an uncertain (not first).
        _record("expert", 1, True, 300, [
            START, _change("human:correction", "policy:task", dropped, 100),
            _change("policy:task", "human:correction", "manual", 150),
            _change("human:correction", "policy:task", "failure:uncertain", 200)]),
        # Seed 2: a drop on a seed the policy solves alone: not precise.
        _record("expert", 2, True, 200, [
            START, _change("hold:correction", "policy:task", dropped, 50)]),
        _record("expert", 3, False, 600, [START]),
    ]
    (off, expert) = summarise_autonomy(records, (OFF, "expert"), "controller")
    assert (off.episodes, off.successes, off.overruns) == (3, 1, 6)
    assert expert.successes == 2 and expert.episodes_with_intervention == 2
    assert expert.interventions.estimate == pytest.approx(3 / 3)
    rows = {t.trigger: t for t in expert.triggers}
    assert (rows[dropped].takeovers, rows[dropped].first, rows[dropped].off_failed) == (2, 2, 1)
    assert rows[dropped].precision.estimate == pytest.approx(0.5)
    assert (rows["failure:uncertain"].takeovers, rows["failure:uncertain"].first) == (1, 0)
    assert expert.first_intervention_median_s == pytest.approx((100 / 20 + 50 / 20) / 2)
    # Human steps: 50 + 100 of 1100; the hold:correction's 150 are the hold's share.
    assert expert.human_share == pytest.approx(150 / 1100)
    assert expert.hold_share == pytest.approx(150 / 1100)
