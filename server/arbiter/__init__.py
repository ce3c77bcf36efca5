"""Who controls the robot: one explicit state machine per session, driven by named signals.

The session worker turns what it sees each control step (operator connected? input fresh?
episode running? paused?) and what the operator asks for (intents) into `Signal`s; the arbiter
answers with a `Transition` or nothing. Every transition is published as a ``control`` event and
every recorded step carries the arbiter's current source and trigger (see "Per-step provenance"
in docs/architecture.md).

The machine is a transition TABLE per mode rather than code paths: the assisted modes of issue 6
are rows in the same machine, e.g. ``(HUMAN, GRASP_REQUESTED) -> (POLICY_GRASP, "manual")`` or
``(POLICY_GRASP, GRASP_FAILED) -> (HUMAN, "failure:{reason}")``. Its states are `ControlState`s,
one more than the recorded `ControlSource`s where authority is split (``grasp_held``: the human
drives the arm, the hand holds the policy's grasp), so split arm/hand authority and corrective
takeover (`corrective_rules`) are tables of this machine too.

What a hand-over DOES is declared here as well, beside the rules: each state names the `Action`s
its entry and exit perform (`STATE_ACTIONS`: open the clutch, start or stop the grasp policy,
hold or free the hand, ...), a rule may add effects of its own (`Rule.effects`), and every
`Transition` carries the actions it performs, in order (exit, effects, entry). The session's
control mode performs them (`server.worker.modes`). An action may answer with a signal (a grasp
that cannot be planned fails at once; `ACTION_ANSWERS`), which the machine then handles through
this same table: no transition is ever applied behind it.
"""

from protocol.control_states import AUTONOMOUS_STATES, CORRECTION_STATES, ControlState
from server.arbiter.machine import ControlArbiter, Transition
from server.arbiter.rules import (
    ACTION_ANSWERS,
    ASSISTED_MODES,
    AVAILABLE_MODES,
    HAND_HELD_STATES,
    HAND_POLICY_MODES,
    MODE_RULES,
    PLANNED_MODES,
    STATE_ACTIONS,
    SUPERSTATE_OF,
    TASK_POLICY_MODES,
    Action,
    Rule,
    StateActions,
    Superstate,
    Table,
    UnknownModeError,
    corrective_rules,
    rules_for,
)
from server.arbiter.states import LIVENESS_SIGNALS, SOURCE_OF, Signal

__all__ = [
    "ACTION_ANSWERS",
    "ASSISTED_MODES",
    "AUTONOMOUS_STATES",
    "AVAILABLE_MODES",
    "CORRECTION_STATES",
    "HAND_HELD_STATES",
    "HAND_POLICY_MODES",
    "LIVENESS_SIGNALS",
    "MODE_RULES",
    "PLANNED_MODES",
    "SOURCE_OF",
    "STATE_ACTIONS",
    "SUPERSTATE_OF",
    "TASK_POLICY_MODES",
    "Action",
    "ControlArbiter",
    "ControlState",
    "Rule",
    "Signal",
    "StateActions",
    "Superstate",
    "Table",
    "Transition",
    "UnknownModeError",
    "corrective_rules",
    "rules_for",
]
