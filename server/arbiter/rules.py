"""The arbiter's table, per mode: which signal moves which state where, and what entering or
leaving each state does (the hand-over actions), side by side so one place says what a
hand-over does.

Actions are performed by the session's control mode (`server.worker.modes`) in the order a
`Transition` lists them: the exit actions of the state left (then of its superstate, unless the
new state shares it), the rule's own effects, then the entry actions (the superstate's, then
the state's). A rule that changes only the trigger performs its effects alone. An action listed
in `ACTION_ANSWERS` may answer with one of its signals, which the machine applies next through
this same table (e.g. ``START_GRASP`` -> ``GRASP_FAILED`` when no grasp can be planned, and
``(POLICY_GRASP, GRASP_FAILED)`` is a row).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

from protocol.control_states import ControlState
from protocol.vocabulary import TakeoverMethod, Trigger, TriggerKind
from server.arbiter.states import LIVENESS_SIGNALS, Signal
from server.errors import ServerError

# --------------------------------------------------------------------------- hand-over actions


class Action(StrEnum):
    """What entering or leaving a state does to the robot's controllers."""

    # The human stops driving: the next engage re-anchors where the robot is then, so nothing
    # jumps when input comes back.
    OPEN_CLUTCH = "open_clutch"
    # The human drives (again): judge their input at once, since the state before may have
    # ignored it (a policy needs no input). Answers with this step's liveness signal.
    JUDGE_INPUT = "judge_input"
    # Plan a grasp on the object's cloud near the palm and start the grasp policy. Answers
    # GRASP_FAILED (with the reason) when no grasp can be planned.
    START_GRASP = "start_grasp"
    # The teleop targets continue from where the policy left the robot: the arm where it IS
    # (a take-over must stop the arm, not finish the stroke), the policy's hand, clutch open.
    ADOPT_POLICY_TARGETS = "adopt_policy_targets"
    STOP_GRASP = "stop_grasp"
    # The hand keeps its commanded posture whatever the operator does (a held grasp) ...
    HOLD_HAND = "hold_hand"
    # ... until the operator's hand drives it again.
    FREE_HAND = "free_hand"
    # The object was let go: the switcher may fire on the next approach.
    REARM_SWITCHER = "rearm_switcher"
    # Copilot: the hand policy closes on the object and grips (adapting to fingertip forces)
    # while the operator's arm carries; the operator's finger input only ever releases.
    START_HAND_GRASP = "start_hand_grasp"
    # ... and opens the hand again, back to its open posture: the next approach starts open.
    RELEASE_HAND = "release_hand"
    # Autonomy: the task policy (re)starts from the state the robot is in now, with the
    # targets in force as its command (whoever set them): its action-chunk plans and failure
    # detectors start afresh, so nothing it planned before a correction is executed after it.
    START_TASK_POLICY = "start_task_policy"


class Superstate(StrEnum):
    """States that share entry and exit actions: moving between two of them performs none."""

    HAND_HELD = "hand_held"  # the hand holds the policy's grasp (split authority)
    HAND_POLICY = "hand_policy"  # copilot: the hand policy grips (split authority)


@dataclass(frozen=True)
class StateActions:
    entry: tuple[Action, ...] = ()
    exit: tuple[Action, ...] = ()


_A = Action
SUPERSTATE_OF: Mapping[ControlState, Superstate] = {
    ControlState.GRASP_HELD: Superstate.HAND_HELD,
    ControlState.GRASP_HELD_HOLD: Superstate.HAND_HELD,
    ControlState.CORRECTION_GRASP_HELD: Superstate.HAND_HELD,
    ControlState.CORRECTION_GRASP_HOLD: Superstate.HAND_HELD,
    ControlState.POLICY_TASK_GRASP_HELD: Superstate.HAND_HELD,
    ControlState.HAND_POLICY: Superstate.HAND_POLICY,
    ControlState.HAND_POLICY_HOLD: Superstate.HAND_POLICY,
}
STATE_ACTIONS: Mapping[ControlState | Superstate, StateActions] = {
    ControlState.HOLD: StateActions(entry=(_A.OPEN_CLUTCH,)),
    ControlState.HUMAN: StateActions(entry=(_A.JUDGE_INPUT,)),
    # Leaving the policy for whatever reason (outcome, takeover, hold): the arm stops where it
    # is, with the policy's hand and the clutch open, and the policy stops.
    ControlState.POLICY_GRASP: StateActions(entry=(_A.OPEN_CLUTCH, _A.START_GRASP),
                                            exit=(_A.ADOPT_POLICY_TARGETS, _A.STOP_GRASP)),
    Superstate.HAND_HELD: StateActions(entry=(_A.HOLD_HAND,), exit=(_A.FREE_HAND,)),
    ControlState.GRASP_HELD: StateActions(entry=(_A.JUDGE_INPUT,)),
    ControlState.GRASP_HELD_HOLD: StateActions(entry=(_A.OPEN_CLUTCH,)),
    # Autonomy: entering the task policy (episode start, hand-back) opens the clutch and
    # restarts the policy from where the robot is; leaving it (take-over, failure, hold) stops
    # the arm where it IS with the policy's hand, clutch open, as a grasp policy's exit does:
    # the operator's first engage re-anchors on the robot's pose, so nothing jumps.
    ControlState.POLICY_TASK: StateActions(entry=(_A.OPEN_CLUTCH, _A.START_TASK_POLICY),
                                           exit=(_A.ADOPT_POLICY_TARGETS,)),
    ControlState.HUMAN_CORRECTION: StateActions(entry=(_A.JUDGE_INPUT,)),
    ControlState.CORRECTION_HOLD: StateActions(entry=(_A.OPEN_CLUTCH,)),
    # The grasp policy inside a correction enters and leaves as in the assisted modes.
    ControlState.CORRECTION_GRASP: StateActions(entry=(_A.OPEN_CLUTCH, _A.START_GRASP),
                                                exit=(_A.ADOPT_POLICY_TARGETS, _A.STOP_GRASP)),
    ControlState.CORRECTION_GRASP_HELD: StateActions(entry=(_A.JUDGE_INPUT,)),
    ControlState.CORRECTION_GRASP_HOLD: StateActions(entry=(_A.OPEN_CLUTCH,)),
    # The task policy's own grasp: the grasp policy enters and leaves as in a correction; the
    # task policy then carries as from a hand-back (its plans afresh, from where the grasp left
    # the robot), and leaving the carry stops the arm where it is, the hand still held.
    ControlState.POLICY_TASK_GRASP: StateActions(entry=(_A.OPEN_CLUTCH, _A.START_GRASP),
                                                 exit=(_A.ADOPT_POLICY_TARGETS, _A.STOP_GRASP)),
    ControlState.POLICY_TASK_GRASP_HELD: StateActions(entry=(_A.OPEN_CLUTCH,
                                                             _A.START_TASK_POLICY),
                                                      exit=(_A.ADOPT_POLICY_TARGETS,)),
    # Entering the grip (hand at the object, or request_grasp) closes the hand; leaving it for
    # whatever reason (the operator's release, the episode's end) opens it. An input loss or a
    # pause stays inside it: the arm stops, the grip goes on, the object does not drop.
    Superstate.HAND_POLICY: StateActions(entry=(_A.START_HAND_GRASP,),
                                         exit=(_A.RELEASE_HAND,)),
    ControlState.HAND_POLICY: StateActions(entry=(_A.JUDGE_INPUT,)),
    ControlState.HAND_POLICY_HOLD: StateActions(entry=(_A.OPEN_CLUTCH,)),
}
ACTION_ANSWERS: Mapping[Action, frozenset[Signal]] = {
    Action.JUDGE_INPUT: LIVENESS_SIGNALS,
    Action.START_GRASP: frozenset({Signal.GRASP_FAILED}),
}
"""The signals an action may answer with; the machine applies them next, through the table."""
HAND_HELD_STATES = frozenset(s for s, group in SUPERSTATE_OF.items()
                             if group == Superstate.HAND_HELD)


# --------------------------------------------------------------------------- the rules


@dataclass(frozen=True)
class Rule:
    target: ControlState
    trigger: str
    """Why the new source is in control; ``{reason}`` is filled from the signal's reason."""
    effects: tuple[Action, ...] = ()
    """What this transition does besides its states' exit and entry actions."""


Table = Mapping[tuple[ControlState, Signal], Rule]
_C = ControlState
# Triggers are the provenance vocabulary of the recordings and the index (`protocol.vocabulary`:
# manual | switcher | failure:<reason> | takeover:<how>): a hold because input stopped is a
# failure of the human source; a pause is someone's manual decision. EPISODE_END only ever
# appears between episodes, where nothing is recorded. A rule's trigger is a template: the
# failure that the signal reports fills in FAILURE's reason.
MANUAL = TriggerKind.MANUAL.value
SWITCHER = TriggerKind.SWITCHER.value
EPISODE_END = TriggerKind.EPISODE_END.value
TAKEOVER_BUTTON = str(Trigger.takeover(TakeoverMethod.BUTTON))
TAKEOVER_MOTION = str(Trigger.takeover(TakeoverMethod.MOTION))
TAKEOVER_REWIND = str(Trigger.takeover(TakeoverMethod.REWIND))
FAILURE = f"{TriggerKind.FAILURE.value}:{{reason}}"


def _failure(reason: str) -> str:
    return str(Trigger.failure(reason))


_HOLD_REASONS: Mapping[Signal, str] = {
    Signal.INPUT_STALE: _failure("stale_input"),
    Signal.NO_INPUT: _failure("no_input"),
    Signal.TRACKING_LOST: _failure("tracking_lost"),
    Signal.OPERATOR_LEFT: _failure("operator_disconnected"),
    Signal.PAUSED: MANUAL,
    Signal.EPISODE_OVER: EPISODE_END,
}
_INPUT_LOSS = (Signal.INPUT_STALE, Signal.NO_INPUT, Signal.TRACKING_LOST)


def _teleop_rules() -> dict[tuple[ControlState, Signal], Rule]:
    rules: dict[tuple[ControlState, Signal], Rule] = {
        (_C.HOLD, Signal.INPUT_FRESH): Rule(_C.HUMAN, MANUAL),
    }
    for signal, reason in _HOLD_REASONS.items():
        # From HUMAN and from HOLD: a hold whose cause changes is a transition too, so the
        # recording says why the robot stood still at every step.
        rules[(_C.HUMAN, signal)] = Rule(_C.HOLD, reason)
        rules[(_C.HOLD, signal)] = Rule(_C.HOLD, reason)
    return rules


def _grasp_rules(*, switcher: bool) -> dict[tuple[ControlState, Signal], Rule]:
    """Teleop plus the grasp hand-over of Neural Teleop Sec. III: human -> policy:grasp ->
    (success) human with the hand held -> (release) human; failure and takeover go straight
    back to the human."""
    rules = _teleop_rules()
    rules[(_C.HUMAN, Signal.GRASP_REQUESTED)] = Rule(_C.POLICY_GRASP, MANUAL)
    if switcher:
        rules[(_C.HUMAN, Signal.SWITCH_FIRED)] = Rule(_C.POLICY_GRASP, SWITCHER)
    rules.update({
        (_C.POLICY_GRASP, Signal.GRASP_SUCCEEDED): Rule(_C.GRASP_HELD, MANUAL),
        (_C.POLICY_GRASP, Signal.GRASP_FAILED): Rule(_C.HUMAN, FAILURE),
        (_C.POLICY_GRASP, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN, TAKEOVER_BUTTON),
        (_C.POLICY_GRASP, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN, TAKEOVER_MOTION),
        # The policy needs no operator input (stale input or lost tracking do not stop it),
        # but nobody supervising it, or a pause, does.
        (_C.POLICY_GRASP, Signal.OPERATOR_LEFT): Rule(_C.HOLD, _failure("operator_disconnected")),
        (_C.POLICY_GRASP, Signal.PAUSED): Rule(_C.HOLD, MANUAL),
        (_C.POLICY_GRASP, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.GRASP_HELD, Signal.HAND_RELEASED): Rule(_C.HUMAN, MANUAL,
                                                    effects=(Action.REARM_SWITCHER,)),
        (_C.GRASP_HELD, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN, TAKEOVER_BUTTON),
        (_C.GRASP_HELD_HOLD, Signal.INPUT_FRESH): Rule(_C.GRASP_HELD, MANUAL),
        (_C.GRASP_HELD_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.GRASP_HELD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.GRASP_HELD, Signal.PAUSED): Rule(_C.GRASP_HELD_HOLD, MANUAL),
        (_C.GRASP_HELD_HOLD, Signal.PAUSED): Rule(_C.GRASP_HELD_HOLD, MANUAL),
    })
    for signal in (*_INPUT_LOSS, Signal.OPERATOR_LEFT):
        # The arm stops but the hand keeps its grasp: the object must not drop because a
        # packet was late.
        rules[(_C.GRASP_HELD, signal)] = Rule(_C.GRASP_HELD_HOLD, _HOLD_REASONS[signal])
        rules[(_C.GRASP_HELD_HOLD, signal)] = Rule(_C.GRASP_HELD_HOLD, _HOLD_REASONS[signal])
    return rules


def _copilot_rules() -> dict[tuple[ControlState, Signal], Rule]:
    """Teleop's arm plus the hand policy's grip (DexGrasp Copilot): human -> (the open hand at
    the object, or request_grasp) the human's arm with the hand policy gripping -> (the
    operator's release: open-hand gesture, trigger release, hand_back) human. The trigger is
    ``manual`` either way: the operator brought the hand there or asked (the control event's
    ``signal`` says which)."""
    rules = _teleop_rules()
    rules.update({
        (_C.HUMAN, Signal.HAND_AT_OBJECT): Rule(_C.HAND_POLICY, MANUAL),
        (_C.HUMAN, Signal.GRASP_REQUESTED): Rule(_C.HAND_POLICY, MANUAL),
        (_C.HAND_POLICY, Signal.HAND_RELEASED): Rule(_C.HUMAN, MANUAL),
        (_C.HAND_POLICY_HOLD, Signal.INPUT_FRESH): Rule(_C.HAND_POLICY, MANUAL),
        (_C.HAND_POLICY, Signal.PAUSED): Rule(_C.HAND_POLICY_HOLD, MANUAL),
        (_C.HAND_POLICY_HOLD, Signal.PAUSED): Rule(_C.HAND_POLICY_HOLD, MANUAL),
        (_C.HAND_POLICY, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.HAND_POLICY_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
    })
    for signal in (*_INPUT_LOSS, Signal.OPERATOR_LEFT):
        # As for a held grasp: the arm stops, the hand keeps gripping.
        rules[(_C.HAND_POLICY, signal)] = Rule(_C.HAND_POLICY_HOLD, _HOLD_REASONS[signal])
        rules[(_C.HAND_POLICY_HOLD, signal)] = Rule(_C.HAND_POLICY_HOLD, _HOLD_REASONS[signal])
    return rules


def corrective_rules() -> dict[tuple[ControlState, Signal], Rule]:
    """``autonomy``, corrective takeover (DexGrasp Copilot, ThriftyDAgger): the task policy
    drives whenever an operator is there to supervise it; the operator takes over (button or
    motion) or a failure detector hands them the robot (``failure:<reason>``); they correct
    and hand back, and the policy continues from the state they left.

    Three states besides the hold: ``policy:task``; ``human:correction``; ``hold:correction``,
    where control is the human's but their input is missing (a detector handed over to an
    operator who was not driving, or their input stopped mid-correction): the robot holds, and
    only the human resumes (their input) or hands back. The policy needs no operator input
    (stale input or lost tracking do not stop it), but nobody connected, or a pause, does: the
    plain hold, which the policy leaves again as soon as someone supervises."""
    rules: dict[tuple[ControlState, Signal], Rule] = {}
    for signal in (Signal.INPUT_FRESH, *_INPUT_LOSS):
        rules[(_C.HOLD, signal)] = Rule(_C.POLICY_TASK, MANUAL)
    for signal in (Signal.OPERATOR_LEFT, Signal.PAUSED, Signal.EPISODE_OVER):
        reason = _HOLD_REASONS[signal]
        rules[(_C.HOLD, signal)] = Rule(_C.HOLD, reason)
        rules[(_C.POLICY_TASK, signal)] = Rule(_C.HOLD, reason)
    rules.update({
        (_C.POLICY_TASK, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN_CORRECTION, TAKEOVER_BUTTON),
        (_C.POLICY_TASK, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN_CORRECTION, TAKEOVER_MOTION),
        (_C.POLICY_TASK, Signal.TASK_POLICY_FAILED): Rule(_C.HUMAN_CORRECTION, FAILURE),
        (_C.HUMAN_CORRECTION, Signal.HAND_BACK): Rule(_C.POLICY_TASK, MANUAL),
        (_C.CORRECTION_HOLD, Signal.HAND_BACK): Rule(_C.POLICY_TASK, MANUAL),
        (_C.CORRECTION_HOLD, Signal.INPUT_FRESH): Rule(_C.HUMAN_CORRECTION, MANUAL),
        (_C.HUMAN_CORRECTION, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.CORRECTION_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        # A branch a rewind starts (before its first step) is the human's: they came back to
        # record the correction, so the policy does not drive it again until they hand back.
        (_C.HOLD, Signal.REWOUND): Rule(_C.CORRECTION_HOLD, TAKEOVER_REWIND),
    })
    for signal in (*_INPUT_LOSS, Signal.OPERATOR_LEFT, Signal.PAUSED):
        # Control stays the human's: the policy does not resume behind their back.
        rules[(_C.HUMAN_CORRECTION, signal)] = Rule(_C.CORRECTION_HOLD, _HOLD_REASONS[signal])
        rules[(_C.CORRECTION_HOLD, signal)] = Rule(_C.CORRECTION_HOLD, _HOLD_REASONS[signal])
    rules.update(_correction_grasp_rules())
    rules.update(_task_grasp_rules())
    return rules


def _correction_grasp_rules() -> dict[tuple[ControlState, Signal], Rule]:
    """A correction may hand the grasp to the grasp policy (``request_grasp``), as the assisted
    modes do: human:correction -> the grasp policy -> (success) the human's arm with the hand
    holding the grasp -> hand_back to the task policy, or the operator's open hand back to their
    own correction. A failure or a take-over gives the correction back to the human at once;
    nobody there, or a pause, holds with control still the human's."""
    rules: dict[tuple[ControlState, Signal], Rule] = {
        (_C.HUMAN_CORRECTION, Signal.GRASP_REQUESTED): Rule(_C.CORRECTION_GRASP, MANUAL),
        (_C.CORRECTION_GRASP, Signal.GRASP_SUCCEEDED): Rule(_C.CORRECTION_GRASP_HELD, MANUAL),
        (_C.CORRECTION_GRASP, Signal.GRASP_FAILED): Rule(_C.HUMAN_CORRECTION, FAILURE),
        (_C.CORRECTION_GRASP, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN_CORRECTION,
                                                             TAKEOVER_BUTTON),
        (_C.CORRECTION_GRASP, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN_CORRECTION,
                                                             TAKEOVER_MOTION),
        (_C.CORRECTION_GRASP, Signal.HAND_BACK): Rule(_C.POLICY_TASK, MANUAL),
        (_C.CORRECTION_GRASP, Signal.OPERATOR_LEFT): Rule(
            _C.CORRECTION_HOLD, _HOLD_REASONS[Signal.OPERATOR_LEFT]),
        (_C.CORRECTION_GRASP, Signal.PAUSED): Rule(_C.CORRECTION_HOLD, MANUAL),
        (_C.CORRECTION_GRASP, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.CORRECTION_GRASP_HELD, Signal.HAND_BACK): Rule(_C.POLICY_TASK, MANUAL),
        (_C.CORRECTION_GRASP_HOLD, Signal.HAND_BACK): Rule(_C.POLICY_TASK, MANUAL),
        (_C.CORRECTION_GRASP_HELD, Signal.HAND_RELEASED): Rule(_C.HUMAN_CORRECTION, MANUAL),
        (_C.CORRECTION_GRASP_HOLD, Signal.INPUT_FRESH): Rule(_C.CORRECTION_GRASP_HELD, MANUAL),
        (_C.CORRECTION_GRASP_HELD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.CORRECTION_GRASP_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
    }
    for signal in (*_INPUT_LOSS, Signal.OPERATOR_LEFT, Signal.PAUSED):
        # The arm stops, the hand keeps its grasp: the object does not drop for a late packet.
        reason = _HOLD_REASONS[signal]
        rules[(_C.CORRECTION_GRASP_HELD, signal)] = Rule(_C.CORRECTION_GRASP_HOLD, reason)
        rules[(_C.CORRECTION_GRASP_HOLD, signal)] = Rule(_C.CORRECTION_GRASP_HOLD, reason)
    return rules


def _task_grasp_rules() -> dict[tuple[ControlState, Signal], Rule]:
    """The task policy hands its own grasp to the grasp policy (`policies.task.grasp_handoff`):
    its closure head asking to close near the object is ``autonomy``'s switch
    (``SWITCH_FIRED``, trigger ``switcher``): policy:task -> the grasp policy -> (success) the
    task policy's arm with the hand holding the grasp -> (the task policy opens its hand:
    ``HAND_RELEASED``) policy:task. A failed grasp gives the task policy the robot back
    (``failure:<reason>``); a take-over or a failure detector gives the human a correction,
    with the hand still holding if it held. Nobody supervising, or a pause, holds; a carry
    holds its grasp through it, and resumes when someone supervises again."""
    hold = _HOLD_REASONS
    rules: dict[tuple[ControlState, Signal], Rule] = {
        (_C.POLICY_TASK, Signal.SWITCH_FIRED): Rule(_C.POLICY_TASK_GRASP, SWITCHER),
        (_C.POLICY_TASK_GRASP, Signal.GRASP_SUCCEEDED): Rule(_C.POLICY_TASK_GRASP_HELD, MANUAL),
        (_C.POLICY_TASK_GRASP, Signal.GRASP_FAILED): Rule(_C.POLICY_TASK, FAILURE),
        (_C.POLICY_TASK_GRASP, Signal.TAKE_OVER_BUTTON): Rule(_C.HUMAN_CORRECTION,
                                                              TAKEOVER_BUTTON),
        (_C.POLICY_TASK_GRASP, Signal.TAKE_OVER_MOTION): Rule(_C.HUMAN_CORRECTION,
                                                              TAKEOVER_MOTION),
        (_C.POLICY_TASK_GRASP_HELD, Signal.HAND_RELEASED): Rule(_C.POLICY_TASK, MANUAL),
        (_C.POLICY_TASK_GRASP_HELD, Signal.TAKE_OVER_BUTTON): Rule(_C.CORRECTION_GRASP_HELD,
                                                                   TAKEOVER_BUTTON),
        (_C.POLICY_TASK_GRASP_HELD, Signal.TAKE_OVER_MOTION): Rule(_C.CORRECTION_GRASP_HELD,
                                                                   TAKEOVER_MOTION),
        (_C.POLICY_TASK_GRASP_HELD, Signal.TASK_POLICY_FAILED): Rule(_C.CORRECTION_GRASP_HELD,
                                                                     FAILURE),
        (_C.POLICY_TASK_GRASP_HELD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
        (_C.GRASP_HELD_HOLD, Signal.EPISODE_OVER): Rule(_C.HOLD, EPISODE_END),
    }
    for signal in (Signal.OPERATOR_LEFT, Signal.PAUSED, Signal.EPISODE_OVER):
        rules[(_C.POLICY_TASK_GRASP, signal)] = Rule(_C.HOLD, hold[signal])
    for signal in (Signal.OPERATOR_LEFT, Signal.PAUSED):
        rules[(_C.POLICY_TASK_GRASP_HELD, signal)] = Rule(_C.GRASP_HELD_HOLD, hold[signal])
        rules[(_C.GRASP_HELD_HOLD, signal)] = Rule(_C.GRASP_HELD_HOLD, hold[signal])
    for signal in (Signal.INPUT_FRESH, *_INPUT_LOSS):
        # As from the plain hold: the policy needs someone supervising, not their input.
        rules[(_C.GRASP_HELD_HOLD, signal)] = Rule(_C.POLICY_TASK_GRASP_HELD, MANUAL)
    return rules


MODE_RULES: Mapping[str, Table] = {
    "teleop": _teleop_rules(),
    "assist-manual": _grasp_rules(switcher=False),
    "assist-neural": _grasp_rules(switcher=True),
    "copilot": _copilot_rules(),
    "autonomy": corrective_rules(),
}
AVAILABLE_MODES: tuple[str, ...] = tuple(MODE_RULES)
ASSISTED_MODES: tuple[str, ...] = ("assist-manual", "assist-neural")
"""Modes that run the grasp policy (and the switcher): a robot the grasp policy exists for."""
HAND_POLICY_MODES: tuple[str, ...] = ("copilot",)
"""Modes that run a hand policy: a robot with a dexterous hand (fingertips to sense)."""
TASK_POLICY_MODES: tuple[str, ...] = ("autonomy",)
"""Modes that run a task policy (`policies.task`): one trained for the session's task and
robot (the shipped ones are for the xArm7 + Ability hand)."""
PLANNED_MODES: tuple[str, ...] = ()
"""Modes the API knows by name but rejects until their policy lands (none at present)."""


class UnknownModeError(ServerError, ValueError):
    """A mode the arbiter has no transition table for."""


def rules_for(mode: str) -> Table:
    """The transition table of `mode`; `UnknownModeError` for a mode that has none."""
    try:
        return MODE_RULES[mode]
    except KeyError:
        raise UnknownModeError(
            f"no arbiter for mode {mode!r}; available: {', '.join(AVAILABLE_MODES)}"
        ) from None
