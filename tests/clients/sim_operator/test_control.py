"""`hand_over_outcome`: what the operator concludes from the server's control events."""

from __future__ import annotations

from clients.sim_operator.control import ControlLog, HandOver, hand_over_outcome
from tests.clients.sim_operator.control_logs import control_log

HANDOVER = ("policy:grasp", "manual", "policy:grasp", "human")


def test_nothing_happened_yet() -> None:
    log = control_log(("human", "manual", "human", "hold"))
    assert hand_over_outcome(log.since(0)).outcome == HandOver.NONE


def test_running_then_held_then_released() -> None:
    log = control_log(HANDOVER)
    status = hand_over_outcome(log.since(0))
    assert status.outcome == HandOver.RUNNING and status.started_trigger == "manual"
    log.record({"source": "human", "trigger": "manual", "state": "human+grasp_held",
                "previous_state": "policy:grasp"}, 5.0)
    assert hand_over_outcome(log.since(0)).outcome == HandOver.HELD
    # The later release does not change what the hand-over's outcome was.
    log.record({"source": "human", "trigger": "manual", "state": "human",
                "previous_state": "human+grasp_held"}, 6.0)
    assert hand_over_outcome(log.since(0)).outcome == HandOver.HELD


def test_failure_in_the_same_step_as_the_hand_over() -> None:
    # No feasible grasp: both transitions arrive together; the state stream never showed it.
    log = control_log(("human", "manual", "human", "hold"), HANDOVER,
               ("human", "failure:no_candidate", "human", "policy:grasp"))
    mark = 1
    status = hand_over_outcome(log.since(mark))
    assert status.outcome == HandOver.FAILED and status.trigger == "failure:no_candidate"


def test_switcher_hand_over_and_take_over() -> None:
    log = control_log(("policy:grasp", "switcher", "policy:grasp", "human"),
               ("human", "takeover:motion", "human", "policy:grasp"))
    status = hand_over_outcome(log.since(0))
    assert status.outcome == HandOver.TAKEN_OVER and status.started_trigger == "switcher"


def test_a_mark_hides_earlier_hand_overs() -> None:
    log = control_log(HANDOVER, ("human", "failure:not_lifted", "human", "policy:grasp"))
    mark = log.mark()
    assert hand_over_outcome(log.since(mark)).outcome == HandOver.NONE
    log.clear()
    assert log.mark() == 0


def test_policy_takeovers_counts_every_announced_take_over() -> None:
    # A switcher take-over, a brief manual one that failed at once, and the policy's own
    # follow-up change within one take-over (not a second take-over).
    log = control_log(("policy:grasp", "switcher", "policy:grasp", "human"),
               ("human", "takeover:motion", "human", "policy:grasp"),
               HANDOVER, ("policy:grasp", "manual", "policy:grasp", "policy:grasp"),
               ("human", "failure:no_candidate", "human", "policy:grasp"),
               ("human", "manual", "human", "human"))
    assert log.policy_takeovers() == ["switcher", "manual"]
    assert ControlLog().policy_takeovers() == []


def test_a_correction_grasp_reads_as_a_hand_over_in_autonomy() -> None:
    grasp = ("policy:grasp", "manual", "correction+policy:grasp", "human:correction")
    held = control_log(("human:correction", "takeover:button", "human:correction", "policy:task"),
                grasp, ("human:correction", "manual", "human:correction+grasp_held",
                        "correction+policy:grasp"))
    assert hand_over_outcome(held.since(1)).outcome == HandOver.HELD
    failed = control_log(grasp, ("human:correction", "failure:not_lifted", "human:correction",
                          "correction+policy:grasp"))
    status = hand_over_outcome(failed.since(0))
    assert status.outcome == HandOver.FAILED and status.trigger == "failure:not_lifted"
