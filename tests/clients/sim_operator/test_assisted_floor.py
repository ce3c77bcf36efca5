"""Quality floors of the assisted modes (Table I): the simulated operators of `tandem eval modes`
through a real server, on fixed pick_place seeds (the shared run of ``conftest.table_i_run``:
seeds 0-7, each played once in each cell, nothing replayed), must succeed, and the grasp policy
and the switcher must have done the grasping.

Each floor is the documented rate p (docs/benchmarks.md, "Assisted modes vs teleop (Table I)",
pick_place expert, seeds 0-59) minus two binomial standard errors at n = 8 episodes, rounded
down: k = floor(n (p - 2 sqrt(p (1 - p) / n))); the success floors take three standard errors,
since a cell with no spare episode fails CI about one run in fifty at the rate measured here
(0.97), and the lift and take-over floors already fail a policy or switcher that does nothing.
The exact binomial chance that a cell performing at the documented rate lands below its floor
is given beside each. The documented figures
predate the 0.25 s success hold (7a5a74d); the run on this machine after it is given as
"measured".
"""

from __future__ import annotations

import math

import pytest

from tests.clients.sim_operator.conftest import TABLE_I_EPISODES, TableIRun

N = TABLE_I_EPISODES


def _floor(p: float, n: int = N, sigmas: float = 2.0) -> int:
    return math.floor(n * (p - sigmas * math.sqrt(p * (1.0 - p) / n)))


# assist-manual-vr (544af4c): 60/60 successes, the policy lifted 60 of 62 hand-overs. A rate of
# 60/60 has no spread to subtract, so p is taken one failure lower, 59/60 (the A/B runs of
# the same cell before it: 59/60 twice).
#   success: p = 59/60 = 0.983, SE = sqrt(0.983 * 0.017 / 8) = 0.045, 3 SE:
#            8 (0.983 - 0.136) = 6.78 -> 6 (P[X < 6] = 0.02 %; at the measured 0.97, 0.13 %)
#   episodes the policy lifted: p = 60/62 = 0.968, SE = 0.062, 8 (0.968 - 0.124) = 6.74 -> 6
#            (P[X < 6] = 0.2 %)
# Measured on this machine (2026-12-24, after 7a5a74d, beside other jobs on the 2 cores), seeds
# 0-7 in four runs: 8, 7, 8, 8 successes and as many lifted (the failure: seed 5's can, not
# lifted in two hand-overs); seeds 0-5 once: 6/6 and 6/6.
MANUAL_SUCCESS_FLOOR = _floor(59 / 60, sigmas=3.0)
MANUAL_LIFTED_FLOOR = _floor(60 / 62)
# assist-neural-vr (run50, b8e79a8): 59/60 successes, the switcher took over in 55 of 60 episodes,
# the policy lifted in 50 of 60.
#   success: p = 59/60, 3 SE: 6.78 -> 6 (P[X < 6] = 0.02 %)
#   episodes the switcher took over: p = 55/60 = 0.917, SE = 0.098, 8 (0.917 - 0.195) = 5.77 -> 5
#            (P[X < 5] = 0.3 %)
#   episodes the policy lifted: p = 50/60 = 0.833, SE = 0.132, 8 (0.833 - 0.264) = 4.56 -> 4
#            (P[X < 4] = 0.5 %)
# Measured on this machine, seeds 0-7 in four runs: 8/8 successes every time, the switcher
# took over in 8/8 every time, the policy lifted 7, 8, 7, 7; seeds 0-5 once: 6/6, 6/6, 5/6.
NEURAL_SUCCESS_FLOOR = _floor(59 / 60, sigmas=3.0)
NEURAL_SWITCHER_FLOOR = _floor(55 / 60)
NEURAL_LIFTED_FLOOR = _floor(50 / 60)


def test_the_floors_are_the_documented_rates_less_their_standard_errors() -> None:
    assert (MANUAL_SUCCESS_FLOOR, MANUAL_LIFTED_FLOOR) == (6, 6)
    assert (NEURAL_SUCCESS_FLOOR, NEURAL_SWITCHER_FLOOR, NEURAL_LIFTED_FLOOR) == (6, 5, 4)


def _played_every_seed(run: TableIRun, cell: str) -> list:
    assert run.run_errors == [], run.run_errors
    records = run.cell(cell)
    assert [r.seed for r in records] == list(range(N)), [r.seed for r in records]
    return records


def _row_agrees(run: TableIRun, cell: str, records: list) -> dict:
    """The report's row counts exactly what the records say (the floors read the records)."""
    row = run.row(cell)
    assert row["episodes"] == len(records)
    assert row["successes"] == sum(r.success for r in records)
    for key in ("policy_grasps", "policy_lifts", "switcher_handovers", "self_grasps"):
        assert row[key] == sum(r.assist[key] for r in records), key
    return row


@pytest.mark.slow
def test_assist_manual_succeeds_on_the_policys_grasps(table_i_run: TableIRun) -> None:
    records = _played_every_seed(table_i_run, "assist-manual-vr")
    row = _row_agrees(table_i_run, "assist-manual-vr", records)
    summary = [(r.seed, r.target_object, r.outcome, r.assist) for r in records]
    # The operator pressed in every episode, and the server handed the robot to the policy.
    assert all(r.assist["grasp_requests"] >= 1 and r.assist["policy_grasps"] >= 1
               for r in records), summary
    assert row["switcher_handovers"] == 0  # nothing but the button hands over in this mode
    lifted = sum(1 for r in records if r.assist["policy_lifts"] >= 1)
    assert lifted >= MANUAL_LIFTED_FLOOR, summary
    assert row["successes"] >= MANUAL_SUCCESS_FLOOR, summary


@pytest.mark.slow
def test_assist_neural_succeeds_on_the_switchers_hand_overs(table_i_run: TableIRun) -> None:
    records = _played_every_seed(table_i_run, "assist-neural-vr")
    row = _row_agrees(table_i_run, "assist-neural-vr", records)
    summary = [(r.seed, r.target_object, r.outcome, r.assist) for r in records]
    assert all(r.assist["grasp_requests"] == 0 for r in records)  # nobody pressed a button
    switched = sum(1 for r in records if r.assist["switcher_handovers"] >= 1)
    assert switched >= NEURAL_SWITCHER_FLOOR, summary
    # In this mode only the switcher hands over: every policy grasp is one of its take-overs.
    assert row["policy_grasps"] == row["switcher_handovers"]
    lifted = sum(1 for r in records if r.assist["policy_lifts"] >= 1)
    assert lifted >= NEURAL_LIFTED_FLOOR, summary
    assert row["successes"] >= NEURAL_SUCCESS_FLOOR, summary
