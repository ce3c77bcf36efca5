"""`handed_over`: when the simulated corrector concludes the robot is theirs, including a
take-over from the task policy's own grasp hand-over (grasping or carrying)."""

from __future__ import annotations

from clients.sim_operator.corrector import handed_over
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
