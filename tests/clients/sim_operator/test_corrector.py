"""`handed_over`: when the simulated corrector concludes the robot is theirs, including a
take-over from the task policy's own grasp hand-over (grasping or carrying); and `Judgement`,
when they step in on their own: a carry that crawls."""

from __future__ import annotations

import numpy as np

from clients.sim_operator.corrector import EXPERT, Judgement, handed_over
from tests.clients.sim_operator.control_logs import control_log

RUNNING = ("policy:task", "manual", "policy:task", "hold")
GRASPING = ("policy:task", "switcher", "policy:task>policy:grasp", "policy:task")
CARRYING = ("policy:task", "manual", "policy:task+grasp_held", "policy:task>policy:grasp")


def test_the_policy_driving_alone_or_with_its_grasp_handed_over_is_not_theirs() -> None:
    for log in (control_log(RUNNING), control_log(RUNNING, GRASPING),
                control_log(RUNNING, GRASPING, CARRYING)):
        assert handed_over(log.changes) is None


def test_a_take_over_from_a_carry_hands_them_the_held_object() -> None:
    taken = ("human:correction", "failure:no_progress", "human:correction+grasp_held",
             "policy:task+grasp_held")
    log = control_log(RUNNING, GRASPING, CARRYING, taken)
    change = handed_over(log.changes)
    assert change is not None and change.trigger == "failure:no_progress"
    # Still theirs after they open the hand (the grasp policy lets go, the correction goes on).
    opened = ("human:correction", "manual", "human:correction", "human:correction+grasp_held")
    assert handed_over(control_log(RUNNING, GRASPING, CARRYING, taken, opened).changes) == change


def test_a_take_over_while_the_grasp_policy_grasps_is_theirs() -> None:
    taken = ("human:correction", "takeover:motion", "human:correction",
             "policy:task>policy:grasp")
    change = handed_over(control_log(RUNNING, GRASPING, taken).changes)
    assert change is not None and change.trigger == "takeover:motion"
    back = ("policy:task", "manual", "policy:task", "human:correction")
    assert handed_over(control_log(RUNNING, GRASPING, taken, back).changes) is None


GOAL = np.array([0.5, 0.2, 0.05])


def _carry(speed_m_s: float, seconds: float, start_m: float = 0.4) -> list[str | None]:
    """Judge a held object carried straight at the box at `speed_m_s` (20 Hz), each step."""
    judgement = Judgement(EXPERT, rest_z=0.02, started=0.0)
    verdicts = []
    for step in range(int(seconds * 20)):
        t = step / 20
        obj = GOAL + np.array([max(start_m - speed_m_s * t, 0.0), 0.0, 0.10])
        verdicts.append(judgement.update(t, obj + (0.0, 0.0, 0.05), obj, GOAL, held=True))
    return verdicts


def test_a_carry_that_crawls_towards_the_box_is_taken_over() -> None:
    verdicts = _carry(0.003, 20.0)  # 3 cm in 10 s
    first = next(i for i, v in enumerate(verdicts) if v is not None)
    assert verdicts[first] == "stalled"
    assert EXPERT.carry_patience_s < first / 20 < EXPERT.carry_patience_s + 10.0


def test_a_carry_that_gets_there_or_waits_over_the_box_is_left_alone() -> None:
    # 5 cm/s to the box, then held over it (lowering, releasing) for the rest of the 20 s
    assert set(_carry(0.05, 20.0)) == {None}


def _rise_from(obj: np.ndarray) -> list[str | None]:
    """Judge the hand letting go of an object resting at `obj` and rising 10 cm a second."""
    judgement = Judgement(EXPERT, rest_z=0.02, started=0.0)
    return [judgement.update(step / 20, obj + (0.0, 0.0, 0.05 + 0.1 * step / 20), obj, GOAL,
                             held=False) for step in range(60)]


def test_a_hand_rising_from_an_object_it_placed_in_the_box_is_left_alone() -> None:
    assert set(_rise_from(GOAL + (0.03, -0.02, 0.0))) == {None}


def test_a_hand_rising_from_an_object_it_dropped_outside_the_box_heads_away() -> None:
    verdicts = _rise_from(GOAL + (0.15, 0.0, -0.03))
    assert "away" in verdicts and "stalled" not in verdicts
