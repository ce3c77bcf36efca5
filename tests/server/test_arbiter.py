"""The control-source state machine: every teleop transition, the no-ops, the assisted modes'
rows and the hand-over actions each transition performs."""

from __future__ import annotations

import pytest

from protocol import ControlSource
from server.arbiter import (
    ACTION_ANSWERS,
    AUTONOMOUS_STATES,
    AVAILABLE_MODES,
    CORRECTION_STATES,
    LIVENESS_SIGNALS,
    MODE_RULES,
    SOURCE_OF,
    STATE_ACTIONS,
    SUPERSTATE_OF,
    Action,
    ControlArbiter,
    ControlState,
    Signal,
    StateActions,
    UnknownModeError,
    corrective_rules,
)
from storage.db.vocabulary import TRIGGER_PATTERN

H, HOLD = ControlSource.HUMAN, ControlSource.HOLD


def test_starts_in_hold_and_fresh_input_hands_control_to_the_human() -> None:
    arbiter = ControlArbiter("teleop", initial_trigger="failure:no_input")
    assert (arbiter.source, arbiter.trigger) == (HOLD, "failure:no_input")
    assert not arbiter.human_drives
    transition = arbiter.apply(Signal.INPUT_FRESH)
    assert transition is not None
    assert (transition.source, transition.target, transition.trigger) == (HOLD, H, "manual")
    assert arbiter.human_drives


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.INPUT_STALE, "failure:stale_input"),
    (Signal.NO_INPUT, "failure:no_input"),
    (Signal.TRACKING_LOST, "failure:tracking_lost"),
    (Signal.OPERATOR_LEFT, "failure:operator_disconnected"),
    (Signal.PAUSED, "manual"),
    (Signal.EPISODE_OVER, "episode_end"),
])
def test_every_hold_reason_takes_control_from_the_human(signal: Signal, trigger: str) -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_FRESH)
    transition = arbiter.apply(signal)
    assert transition is not None and transition.target == HOLD and transition.trigger == trigger
    assert arbiter.apply(signal) is None  # repeating the cause changes nothing


def test_a_hold_whose_cause_changes_is_a_transition() -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_STALE)
    transition = arbiter.apply(Signal.OPERATOR_LEFT)
    assert transition is not None
    assert (transition.source, transition.target) == (HOLD, HOLD)
    assert transition.trigger == "failure:operator_disconnected"


def test_fresh_input_while_driving_is_no_transition() -> None:
    arbiter = ControlArbiter("teleop")
    arbiter.apply(Signal.INPUT_FRESH)
    assert arbiter.apply(Signal.INPUT_FRESH) is None
    assert arbiter.accepts(Signal.INPUT_STALE)


def test_unknown_modes_are_refused() -> None:
    assert AVAILABLE_MODES == ("teleop", "assist-manual", "assist-neural", "copilot", "autonomy")
    with pytest.raises(UnknownModeError, match="available: teleop, assist-manual"):
        ControlArbiter("rewind")


def test_recorded_triggers_use_the_provenance_vocabulary() -> None:
    # Everything but the between-episodes hold is recorded and indexed.
    for rules in [*MODE_RULES.values(), corrective_rules()]:
        for rule in rules.values():
            trigger = rule.trigger.format(reason="no_candidate")
            if trigger != "episode_end":
                assert TRIGGER_PATTERN.fullmatch(trigger), rule.trigger


# --------------------------------------------------------------------------- assisted modes

G = ControlSource.POLICY_GRASP
S = ControlState


def _driving(mode: str) -> ControlArbiter:
    arbiter = ControlArbiter(mode, initial_trigger="failure:no_input")
    arbiter.apply(Signal.INPUT_FRESH)
    return arbiter


def _run(arbiter: ControlArbiter, *steps: tuple[Signal, str | None]) -> list[tuple[str, str, str]]:
    out = []
    for signal, reason in steps:
        transition = arbiter.apply(signal, reason)
        assert transition is not None, (arbiter.state, signal)
        out.append((transition.source.value, transition.target.value, transition.trigger))
    return out


@pytest.mark.parametrize("mode", ["assist-manual", "assist-neural"])
def test_request_grasp_success_hold_and_release(mode: str) -> None:
    arbiter = _driving(mode)
    assert _run(arbiter, (Signal.GRASP_REQUESTED, None)) == [("human", "policy:grasp", "manual")]
    assert arbiter.policy_drives and not arbiter.human_drives
    assert _run(arbiter, (Signal.GRASP_SUCCEEDED, None)) == [("policy:grasp", "human", "manual")]
    assert arbiter.state == S.GRASP_HELD and arbiter.hand_held and arbiter.human_drives
    assert _run(arbiter, (Signal.HAND_RELEASED, None)) == [("human", "human", "manual")]
    assert arbiter.state == S.HUMAN and not arbiter.hand_held


def test_only_the_neural_mode_listens_to_the_switcher() -> None:
    assert _driving("assist-manual").apply(Signal.SWITCH_FIRED) is None
    assert _driving("teleop").apply(Signal.GRASP_REQUESTED) is None
    arbiter = _driving("assist-neural")
    assert _run(arbiter, (Signal.SWITCH_FIRED, None)) == [("human", "policy:grasp", "switcher")]


def test_a_grasp_cannot_be_requested_while_holding() -> None:
    arbiter = ControlArbiter("assist-manual")
    assert not arbiter.accepts(Signal.GRASP_REQUESTED)
    assert arbiter.apply(Signal.GRASP_REQUESTED) is None


@pytest.mark.parametrize(("signal", "reason", "trigger"), [
    (Signal.GRASP_FAILED, "not_lifted", "failure:not_lifted"),
    (Signal.GRASP_FAILED, "no_candidate", "failure:no_candidate"),
    (Signal.TAKE_OVER_BUTTON, None, "takeover:button"),
    (Signal.TAKE_OVER_MOTION, None, "takeover:motion"),
])
def test_failure_and_takeover_return_control_to_the_human(signal: Signal, reason: str | None,
                                                          trigger: str) -> None:
    arbiter = _driving("assist-neural")
    arbiter.apply(Signal.SWITCH_FIRED)
    assert _run(arbiter, (signal, reason)) == [("policy:grasp", "human", trigger)]
    assert arbiter.state == S.HUMAN


@pytest.mark.parametrize("signal", [Signal.INPUT_STALE, Signal.NO_INPUT, Signal.TRACKING_LOST,
                                    Signal.INPUT_FRESH])
def test_the_policy_needs_no_operator_input(signal: Signal) -> None:
    arbiter = _driving("assist-manual")
    arbiter.apply(Signal.GRASP_REQUESTED)
    assert arbiter.apply(signal) is None and arbiter.source == G


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.OPERATOR_LEFT, "failure:operator_disconnected"),
    (Signal.PAUSED, "manual"),
    (Signal.EPISODE_OVER, "episode_end"),
])
def test_an_unsupervised_or_paused_policy_holds(signal: Signal, trigger: str) -> None:
    arbiter = _driving("assist-manual")
    arbiter.apply(Signal.GRASP_REQUESTED)
    assert _run(arbiter, (signal, None)) == [("policy:grasp", "hold", trigger)]
    assert _run(arbiter, (Signal.INPUT_FRESH, None)) == [("hold", "human", "manual")]


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.INPUT_STALE, "failure:stale_input"),
    (Signal.NO_INPUT, "failure:no_input"),
    (Signal.TRACKING_LOST, "failure:tracking_lost"),
    (Signal.OPERATOR_LEFT, "failure:operator_disconnected"),
    (Signal.PAUSED, "manual"),
])
def test_input_loss_while_the_grasp_is_held_keeps_the_hand_closed(signal: Signal,
                                                                  trigger: str) -> None:
    arbiter = _driving("assist-manual")
    _run(arbiter, (Signal.GRASP_REQUESTED, None), (Signal.GRASP_SUCCEEDED, None))
    assert _run(arbiter, (signal, None)) == [("human", "hold", trigger)]
    assert arbiter.hand_held and arbiter.state == S.GRASP_HELD_HOLD
    assert arbiter.apply(Signal.HAND_RELEASED) is None  # a held robot ignores the hand
    assert _run(arbiter, (Signal.INPUT_FRESH, None)) == [("hold", "human", "manual")]
    assert arbiter.state == S.GRASP_HELD


def test_episode_end_while_the_grasp_is_held_clears_it() -> None:
    arbiter = _driving("assist-manual")
    _run(arbiter, (Signal.GRASP_REQUESTED, None), (Signal.GRASP_SUCCEEDED, None))
    assert _run(arbiter, (Signal.EPISODE_OVER, None)) == [("human", "hold", "episode_end")]
    assert arbiter.state == S.HOLD and not arbiter.hand_held


def test_take_over_releases_a_held_grasp_at_once() -> None:
    arbiter = _driving("assist-manual")
    _run(arbiter, (Signal.GRASP_REQUESTED, None), (Signal.GRASP_SUCCEEDED, None))
    assert _run(arbiter, (Signal.TAKE_OVER_BUTTON, None)) == [("human", "human",
                                                                "takeover:button")]
    assert not arbiter.hand_held


def test_corrective_takeover_rows() -> None:
    arbiter = ControlArbiter("autonomy", rules=corrective_rules())
    arbiter.state = ControlState.POLICY_TASK  # a task policy would be started by its mode
    assert _run(arbiter, (Signal.TAKE_OVER_MOTION, None)) == [
        ("policy:task", "human:correction", "takeover:motion")]
    assert arbiter.human_drives
    assert _run(arbiter, (Signal.HAND_BACK, None)) == [
        ("human:correction", "policy:task", "manual")]
    assert _run(arbiter, (Signal.TASK_POLICY_FAILED, "stuck")) == [
        ("policy:task", "human:correction", "failure:stuck")]
    assert _run(arbiter, (Signal.INPUT_STALE, None)) == [
        ("human:correction", "hold", "failure:stale_input")]


# --------------------------------------------------------------------------- autonomy

T, HC, CH = S.POLICY_TASK, S.HUMAN_CORRECTION, S.CORRECTION_HOLD


def _autonomy() -> ControlArbiter:
    return ControlArbiter("autonomy", initial_trigger="failure:no_input")


def _states(arbiter: ControlArbiter, *signals: Signal | tuple[Signal, str]
            ) -> list[tuple[str, str, str, tuple[str, ...]]]:
    out = []
    for item in signals:
        signal, reason = item if isinstance(item, tuple) else (item, None)
        transition = arbiter.apply(signal, reason)
        if transition is not None:
            out.append((transition.previous_state.value, transition.state.value,
                        transition.trigger, tuple(a.value for a in transition.actions)))
    return out


def test_the_task_policy_drives_whenever_someone_supervises() -> None:
    arbiter = _autonomy()
    assert _states(arbiter, Signal.OPERATOR_LEFT) == [
        ("hold", "hold", "failure:operator_disconnected", ())]
    # Connected is enough: the policy needs no input (stale, none, lost tracking: it goes on).
    assert _states(arbiter, Signal.NO_INPUT) == [
        ("hold", "policy:task", "manual", ("open_clutch", "start_task_policy"))]
    assert _states(arbiter, Signal.INPUT_STALE, Signal.TRACKING_LOST, Signal.INPUT_FRESH) == []
    assert arbiter.policy_drives and not arbiter.human_drives
    assert SOURCE_OF[arbiter.state] == ControlSource.POLICY_TASK
    # Nobody supervising, or a pause: the policy stops (its targets adopted) and resumes after.
    assert _states(arbiter, Signal.PAUSED) == [
        ("policy:task", "hold", "manual", ("adopt_policy_targets", "open_clutch"))]
    assert _states(arbiter, Signal.INPUT_FRESH)[0][1] == "policy:task"
    assert _states(arbiter, Signal.OPERATOR_LEFT)[0][:3] == (
        "policy:task", "hold", "failure:operator_disconnected")


def test_take_overs_and_failures_hand_the_robot_to_the_human_and_hand_back_returns_it() -> None:
    for signal, trigger in ((Signal.TAKE_OVER_BUTTON, "takeover:button"),
                            (Signal.TAKE_OVER_MOTION, "takeover:motion"),
                            ((Signal.TASK_POLICY_FAILED, "object_dropped"),
                             "failure:object_dropped"),
                            ((Signal.TASK_POLICY_FAILED, "policy_invalid"),
                             "failure:policy_invalid")):
        arbiter = _autonomy()
        _states(arbiter, Signal.INPUT_FRESH)
        assert _states(arbiter, signal) == [
            ("policy:task", "human:correction", trigger, ("adopt_policy_targets",
                                                          "judge_input"))]
        assert arbiter.human_drives and SOURCE_OF[HC] == ControlSource.HUMAN_CORRECTION
        assert _states(arbiter, Signal.HAND_BACK) == [
            ("human:correction", "policy:task", "manual", ("open_clutch",
                                                           "start_task_policy"))]
    # What the policy does not listen to: a request_grasp, a release.
    assert not arbiter.accepts(Signal.GRASP_REQUESTED)
    assert not arbiter.accepts(Signal.HAND_RELEASED)


def test_a_correction_without_input_holds_until_the_human_drives_or_hands_back() -> None:
    arbiter = _autonomy()
    _states(arbiter, Signal.INPUT_FRESH, (Signal.TASK_POLICY_FAILED, "no_progress"))
    # Handed to an operator who is not driving (JUDGE_INPUT answers no_input): a hold that is
    # still the human's; the policy does not resume behind their back.
    assert _states(arbiter, Signal.NO_INPUT) == [
        ("human:correction", "hold:correction", "failure:no_input", ("open_clutch",))]
    assert SOURCE_OF[CH] == ControlSource.HOLD and not arbiter.human_drives
    assert _states(arbiter, Signal.INPUT_STALE, Signal.PAUSED) == [
        ("hold:correction", "hold:correction", "failure:stale_input", ()),
        ("hold:correction", "hold:correction", "manual", ())]
    assert _states(arbiter, Signal.INPUT_FRESH) == [
        ("hold:correction", "human:correction", "manual", ("judge_input",))]
    _states(arbiter, Signal.OPERATOR_LEFT)
    assert arbiter.state == CH
    assert _states(arbiter, Signal.HAND_BACK) == [
        ("hold:correction", "policy:task", "manual", ("open_clutch", "start_task_policy"))]
    for state in (T, HC, CH):
        arbiter.state = state
        assert _states(arbiter, Signal.EPISODE_OVER)[0][1:3] == ("hold", "episode_end")


def test_the_autonomy_table_is_the_modes_table() -> None:
    assert MODE_RULES["autonomy"] == corrective_rules()
    assert {state for state, _ in corrective_rules()} == {S.HOLD, T, HC, CH, CG, CGH, CGW,
                                                          TG, TGH, S.GRASP_HELD_HOLD}
    assert {HC, CH, CG, CGH, CGW} == CORRECTION_STATES
    assert {T, TG, TGH} == AUTONOMOUS_STATES


CG, CGH, CGW = S.CORRECTION_GRASP, S.CORRECTION_GRASP_HELD, S.CORRECTION_GRASP_HOLD
TG, TGH = S.POLICY_TASK_GRASP, S.POLICY_TASK_GRASP_HELD


def _correcting() -> ControlArbiter:
    arbiter = _autonomy()
    _states(arbiter, Signal.INPUT_FRESH, Signal.TAKE_OVER_BUTTON)
    assert arbiter.state == HC
    return arbiter


def test_a_correction_hands_the_grasp_to_the_grasp_policy_and_back_to_the_task_policy() -> None:
    arbiter = _correcting()
    assert _states(arbiter, Signal.GRASP_REQUESTED) == [
        ("human:correction", "correction+policy:grasp", "manual",
         ("open_clutch", "start_grasp"))]
    assert arbiter.policy_drives and not arbiter.human_drives
    assert SOURCE_OF[CG] == ControlSource.POLICY_GRASP
    # Input does not matter to the grasp policy; its success gives the arm back, hand held.
    assert _states(arbiter, Signal.INPUT_STALE, Signal.GRASP_SUCCEEDED) == [
        ("correction+policy:grasp", "human:correction+grasp_held", "manual",
         ("adopt_policy_targets", "stop_grasp", "hold_hand", "judge_input"))]
    assert arbiter.hand_held and arbiter.human_drives
    assert SOURCE_OF[CGH] == ControlSource.HUMAN_CORRECTION
    # An input loss holds the arm and keeps the grasp; the operator's input resumes it.
    assert _states(arbiter, Signal.NO_INPUT, Signal.INPUT_FRESH) == [
        ("human:correction+grasp_held", "hold:correction+grasp_held", "failure:no_input",
         ("open_clutch",)),
        ("hold:correction+grasp_held", "human:correction+grasp_held", "manual",
         ("judge_input",))]
    assert _states(arbiter, Signal.HAND_BACK) == [
        ("human:correction+grasp_held", "policy:task", "manual",
         ("free_hand", "open_clutch", "start_task_policy"))]


@pytest.mark.parametrize(("signal", "target", "trigger"), [
    ((Signal.GRASP_FAILED, "not_lifted"), "human:correction", "failure:not_lifted"),
    (Signal.TAKE_OVER_MOTION, "human:correction", "takeover:motion"),
    (Signal.TAKE_OVER_BUTTON, "human:correction", "takeover:button"),
    (Signal.PAUSED, "hold:correction", "manual"),
    (Signal.OPERATOR_LEFT, "hold:correction", "failure:operator_disconnected"),
    (Signal.HAND_BACK, "policy:task", "manual"),
    (Signal.EPISODE_OVER, "hold", "episode_end"),
])
def test_a_correction_grasp_that_ends_otherwise_stops_the_grasp_policy(
        signal: Signal | tuple[Signal, str], target: str, trigger: str) -> None:
    arbiter = _correcting()
    _states(arbiter, Signal.GRASP_REQUESTED)
    [(_, state, why, actions)] = _states(arbiter, signal)
    assert (state, why) == (target, trigger)
    assert actions[:2] == ("adopt_policy_targets", "stop_grasp")


def test_an_open_hand_releases_a_correction_grasp_to_the_correcting_human() -> None:
    arbiter = _correcting()
    _states(arbiter, Signal.GRASP_REQUESTED, Signal.GRASP_SUCCEEDED)
    assert _states(arbiter, Signal.HAND_RELEASED) == [
        ("human:correction+grasp_held", "human:correction", "manual",
         ("free_hand", "judge_input"))]
    # The policy driving has no grasp to be asked for; the grasp is the correction's.
    assert not _autonomy().accepts(Signal.GRASP_REQUESTED)


# --------------------------------------------------------------------------- hand-over actions

A = Action


def _actions_along(mode: str, *steps: Signal) -> list[tuple[str, tuple[Action, ...]]]:
    arbiter = ControlArbiter(mode, initial_trigger="failure:no_input")
    out = []
    for signal in steps:
        transition = arbiter.apply(signal, "not_lifted")
        assert transition is not None, (arbiter.state, signal)
        out.append((f"{transition.previous_state.value}->{transition.state.value}",
                    transition.actions))
    return out


def test_a_grasp_hand_over_performs_what_its_states_declare() -> None:
    assert _actions_along(
        "assist-manual", Signal.INPUT_FRESH, Signal.GRASP_REQUESTED, Signal.GRASP_SUCCEEDED,
        Signal.INPUT_STALE, Signal.INPUT_FRESH, Signal.HAND_RELEASED) == [
        ("hold->human", (A.JUDGE_INPUT,)),
        ("human->policy:grasp", (A.OPEN_CLUTCH, A.START_GRASP)),
        # Exit the policy (adopt where it left the robot, stop it), enter the held hand.
        ("policy:grasp->human+grasp_held",
         (A.ADOPT_POLICY_TARGETS, A.STOP_GRASP, A.HOLD_HAND, A.JUDGE_INPUT)),
        # Inside the hand-held superstate the hand is neither freed nor held again.
        ("human+grasp_held->hold+grasp_held", (A.OPEN_CLUTCH,)),
        ("hold+grasp_held->human+grasp_held", (A.JUDGE_INPUT,)),
        # The rule's own effect sits between the exit and the entry actions.
        ("human+grasp_held->human", (A.FREE_HAND, A.REARM_SWITCHER, A.JUDGE_INPUT)),
    ]


def test_only_a_release_rearms_the_switcher() -> None:
    took_over = _actions_along("assist-manual", Signal.INPUT_FRESH, Signal.GRASP_REQUESTED,
                               Signal.GRASP_SUCCEEDED, Signal.TAKE_OVER_BUTTON)
    assert took_over[-1] == ("human+grasp_held->human", (A.FREE_HAND, A.JUDGE_INPUT))
    ended = _actions_along("assist-manual", Signal.INPUT_FRESH, Signal.GRASP_REQUESTED,
                           Signal.GRASP_SUCCEEDED, Signal.INPUT_STALE, Signal.EPISODE_OVER)
    assert ended[-1] == ("hold+grasp_held->hold", (A.FREE_HAND, A.OPEN_CLUTCH))


@pytest.mark.parametrize(("signal", "entry"), [
    (Signal.GRASP_FAILED, (A.JUDGE_INPUT,)),
    (Signal.TAKE_OVER_MOTION, (A.JUDGE_INPUT,)),
    (Signal.OPERATOR_LEFT, (A.OPEN_CLUTCH,)),
    (Signal.EPISODE_OVER, (A.OPEN_CLUTCH,)),
])
def test_leaving_the_policy_always_adopts_its_targets_and_stops_it(signal: Signal,
                                                                   entry: tuple[Action, ...]
                                                                   ) -> None:
    left = _actions_along("assist-neural", Signal.INPUT_FRESH, Signal.SWITCH_FIRED, signal)[-1]
    assert left[1] == (A.ADOPT_POLICY_TARGETS, A.STOP_GRASP, *entry)


def test_a_change_of_trigger_alone_performs_nothing() -> None:
    assert _actions_along("teleop", Signal.INPUT_STALE, Signal.OPERATOR_LEFT) == [
        ("hold->hold", ()), ("hold->hold", ())]


def test_who_drives_decides_the_clutch_and_the_input_judgement() -> None:
    """Every state the human stops driving in opens the clutch on entry (no jump when input
    returns); every state the human drives in judges their input on entry (the state before
    may have ignored it)."""
    for state in ControlState:
        entry = STATE_ACTIONS[state].entry
        human = SOURCE_OF[state] in (ControlSource.HUMAN, ControlSource.HUMAN_CORRECTION)
        assert (A.JUDGE_INPUT in entry) == human, state
        assert (A.OPEN_CLUTCH in entry) == (not human), state


def test_every_answer_an_action_may_give_is_a_row_of_the_table() -> None:
    """A chained transition goes through the table: where an action that may answer runs on
    entry, the state has a row for each answer that is not an input judgement (a state may
    ignore the input, e.g. the policy's)."""
    for rules in [*MODE_RULES.values(), corrective_rules()]:
        for rule in rules.values():
            group = SUPERSTATE_OF.get(rule.target)
            held = STATE_ACTIONS[group] if group is not None else StateActions()
            entry = (*held.entry, *STATE_ACTIONS[rule.target].entry)
            for action in entry:
                for answer in ACTION_ANSWERS.get(action, frozenset()) - LIVENESS_SIGNALS:
                    assert (rule.target, answer) in rules, (rule.target, action, answer)


# --------------------------------------------------------------------------- copilot

HAND_POLICY, HAND_POLICY_HOLD = S.HAND_POLICY, S.HAND_POLICY_HOLD


@pytest.mark.parametrize("start", [Signal.HAND_AT_OBJECT, Signal.GRASP_REQUESTED])
def test_copilot_grips_on_the_hand_at_the_object_or_a_request_and_releases(start: Signal
                                                                           ) -> None:
    arbiter = _driving("copilot")
    # The step stays the human's: the human drives the arm, the hand policy grips.
    assert _run(arbiter, (start, None)) == [("human", "human", "manual")]
    assert arbiter.state == HAND_POLICY and arbiter.human_drives and not arbiter.policy_drives
    assert not arbiter.hand_held  # no posture held still: the policy keeps gripping
    assert _run(arbiter, (Signal.HAND_RELEASED, None)) == [("human", "human", "manual")]
    assert arbiter.state == S.HUMAN


def test_copilot_only_grips_from_the_human_and_only_releases_a_grip() -> None:
    arbiter = ControlArbiter("copilot")
    assert not arbiter.accepts(Signal.HAND_AT_OBJECT)  # a hold: nobody brought the hand
    assert not arbiter.accepts(Signal.GRASP_REQUESTED)
    arbiter = _driving("copilot")
    assert not arbiter.accepts(Signal.HAND_RELEASED)  # nothing to release
    for signal in (Signal.SWITCH_FIRED, Signal.TAKE_OVER_BUTTON, Signal.GRASP_SUCCEEDED):
        assert not arbiter.accepts(signal), signal
    for mode in ("teleop", "assist-manual", "assist-neural"):
        assert not _driving(mode).accepts(Signal.HAND_AT_OBJECT), mode


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.INPUT_STALE, "failure:stale_input"),
    (Signal.NO_INPUT, "failure:no_input"),
    (Signal.TRACKING_LOST, "failure:tracking_lost"),
    (Signal.OPERATOR_LEFT, "failure:operator_disconnected"),
    (Signal.PAUSED, "manual"),
])
def test_copilot_input_loss_stops_the_arm_and_keeps_the_grip(signal: Signal, trigger: str
                                                             ) -> None:
    arbiter = _driving("copilot")
    arbiter.apply(Signal.HAND_AT_OBJECT)
    assert _run(arbiter, (signal, None)) == [("human", "hold", trigger)]
    assert arbiter.state == HAND_POLICY_HOLD
    assert arbiter.apply(Signal.HAND_RELEASED) is None  # a held robot ignores the hand
    assert _run(arbiter, (Signal.INPUT_FRESH, None)) == [("hold", "human", "manual")]
    assert arbiter.state == HAND_POLICY


def test_copilot_hand_overs_close_and_open_the_hand_once() -> None:
    assert _actions_along(
        "copilot", Signal.INPUT_FRESH, Signal.HAND_AT_OBJECT, Signal.INPUT_STALE,
        Signal.INPUT_FRESH, Signal.HAND_RELEASED) == [
        ("hold->human", (A.JUDGE_INPUT,)),
        ("human->human+policy:hand", (A.START_HAND_GRASP, A.JUDGE_INPUT)),
        # Inside the grip the hand is neither closed nor opened again.
        ("human+policy:hand->hold+policy:hand", (A.OPEN_CLUTCH,)),
        ("hold+policy:hand->human+policy:hand", (A.JUDGE_INPUT,)),
        ("human+policy:hand->human", (A.RELEASE_HAND, A.JUDGE_INPUT)),
    ]
    ended = _actions_along("copilot", Signal.INPUT_FRESH, Signal.GRASP_REQUESTED,
                           Signal.PAUSED, Signal.EPISODE_OVER)
    assert ended[-1] == ("hold+policy:hand->hold", (A.RELEASE_HAND, A.OPEN_CLUTCH))


def test_a_rewound_autonomy_branch_starts_in_the_humans_hands() -> None:
    arbiter = _autonomy()  # a fresh episode's arbiter, as a rewind's branch gets
    assert _states(arbiter, Signal.REWOUND) == [
        ("hold", "hold:correction", "takeover:rewind", ("open_clutch",))]
    # Their input makes it a correction; the policy drives again only after hand_back.
    assert _states(arbiter, Signal.NO_INPUT, Signal.INPUT_FRESH) == [
        ("hold:correction", "hold:correction", "failure:no_input", ()),
        ("hold:correction", "human:correction", "manual", ("judge_input",))]
    assert _states(arbiter, Signal.HAND_BACK)[0][1:3] == ("policy:task", "manual")
    # Only the autonomy table takes the signal: elsewhere a branch starts as any episode.
    for mode in ("teleop", "assist-manual", "assist-neural", "copilot"):
        assert not ControlArbiter(mode, initial_trigger="failure:no_input").accepts(
            Signal.REWOUND)


# ---------------------------------------------------------------- the task policy's grasp


def _task_grasping() -> ControlArbiter:
    arbiter = _autonomy()
    _states(arbiter, Signal.INPUT_FRESH)
    assert _states(arbiter, Signal.SWITCH_FIRED) == [
        ("policy:task", "policy:task>policy:grasp", "switcher",
         ("adopt_policy_targets", "open_clutch", "start_grasp"))]
    return arbiter


def test_the_task_policy_hands_its_grasp_over_and_carries_with_the_hand_held() -> None:
    arbiter = _task_grasping()
    # Autonomous throughout: the task policy's authority, never a correction step.
    assert SOURCE_OF[TG] == SOURCE_OF[TGH] == ControlSource.POLICY_TASK
    assert arbiter.policy_drives and not arbiter.human_drives
    assert _states(arbiter, Signal.INPUT_STALE, Signal.GRASP_SUCCEEDED) == [
        ("policy:task>policy:grasp", "policy:task+grasp_held", "manual",
         ("adopt_policy_targets", "stop_grasp", "hold_hand", "open_clutch",
          "start_task_policy"))]
    assert arbiter.hand_held and arbiter.policy_drives
    # Nobody supervising holds the arm and keeps the grasp; someone back resumes the carry.
    assert _states(arbiter, Signal.OPERATOR_LEFT, Signal.NO_INPUT) == [
        ("policy:task+grasp_held", "hold+grasp_held", "failure:operator_disconnected",
         ("adopt_policy_targets", "open_clutch")),
        ("hold+grasp_held", "policy:task+grasp_held", "manual",
         ("open_clutch", "start_task_policy"))]
    # The task policy opening its hand lets the grasp go: the hand is its own again.
    assert _states(arbiter, Signal.HAND_RELEASED) == [
        ("policy:task+grasp_held", "policy:task", "manual",
         ("adopt_policy_targets", "free_hand", "open_clutch", "start_task_policy"))]
    assert not arbiter.hand_held


@pytest.mark.parametrize(("signal", "target", "trigger"), [
    ((Signal.GRASP_FAILED, "not_lifted"), "policy:task", "failure:not_lifted"),
    (Signal.TAKE_OVER_MOTION, "human:correction", "takeover:motion"),
    (Signal.TAKE_OVER_BUTTON, "human:correction", "takeover:button"),
    (Signal.PAUSED, "hold", "manual"),
    (Signal.OPERATOR_LEFT, "hold", "failure:operator_disconnected"),
    (Signal.EPISODE_OVER, "hold", "episode_end"),
])
def test_a_task_policy_grasp_that_ends_otherwise_stops_the_grasp_policy(
        signal: Signal | tuple[Signal, str], target: str, trigger: str) -> None:
    arbiter = _task_grasping()
    [(_, state, why, actions)] = _states(arbiter, signal)
    assert (state, why) == (target, trigger)
    assert actions[:2] == ("adopt_policy_targets", "stop_grasp")


@pytest.mark.parametrize(("signal", "trigger"), [
    (Signal.TAKE_OVER_BUTTON, "takeover:button"),
    (Signal.TAKE_OVER_MOTION, "takeover:motion"),
    ((Signal.TASK_POLICY_FAILED, "no_progress"), "failure:no_progress"),
])
def test_taking_over_a_carry_keeps_the_grasp_held(signal: Signal | tuple[Signal, str],
                                                  trigger: str) -> None:
    arbiter = _task_grasping()
    _states(arbiter, Signal.GRASP_SUCCEEDED)
    assert _states(arbiter, signal) == [
        ("policy:task+grasp_held", "human:correction+grasp_held", trigger,
         ("adopt_policy_targets", "judge_input"))]
    assert arbiter.hand_held and arbiter.human_drives
    assert not _autonomy().accepts(Signal.HAND_RELEASED)  # only a held grasp is let go
