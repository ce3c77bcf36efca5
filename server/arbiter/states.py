"""The arbiter's words: the signals it is fed, and the source each of its states records.

Its states themselves (`ControlState`, and the groups of them a correction or the task policy
holds) are `protocol.control_states`: every ``control`` event names one, so the clients read
the same words."""

from __future__ import annotations

from collections.abc import Mapping
from enum import StrEnum

from protocol import ControlSource
from protocol.control_states import ControlState


class Signal(StrEnum):
    """What the worker observed or was asked. The liveness signals are raised every step."""

    INPUT_FRESH = "input_fresh"  # connected, running, latest input younger than stale_input_ms
    INPUT_STALE = "input_stale"  # connected, but the latest input is too old
    NO_INPUT = "no_input"  # connected, but nothing to apply has arrived yet
    TRACKING_LOST = "tracking_lost"  # the latest hand sample's tracking confidence is too low
    OPERATOR_LEFT = "operator_left"  # no operator connection
    PAUSED = "paused"  # the session is paused
    EPISODE_OVER = "episode_over"  # between episodes: the last one ended, the next not started
    # Assisted modes (issue 6).
    GRASP_REQUESTED = "grasp_requested"  # the operator's request_grasp intent
    SWITCH_FIRED = "switch_fired"  # the switcher's probability crossed its threshold
    GRASP_SUCCEEDED = "grasp_succeeded"  # the grasp policy lifted the object: hand it back
    GRASP_FAILED = "grasp_failed"  # not lifted / timeout / no feasible candidate (reason given)
    TAKE_OVER_BUTTON = "take_over_button"  # the operator's take_over intent
    TAKE_OVER_MOTION = "take_over_motion"  # the clutched device moved beyond the threshold
    HAND_RELEASED = "hand_released"  # the operator opened the hand / sent hand_back
    # Copilot (issue 25): the human's arm, the hand policy's hand.
    HAND_AT_OBJECT = "hand_at_object"  # the open hand's grasp site came within reach of the object
    # Autonomy with corrective takeover (issue 26): the task policy drives, the human corrects.
    TASK_POLICY_FAILED = "task_policy_failed"  # a failure detector fired (its reason given)
    HAND_BACK = "hand_back"  # the correcting human returns control to the task policy
    REWOUND = "rewound"  # the episode starts from a rewind: the human records the correction


SOURCE_OF: Mapping[ControlState, ControlSource] = {
    ControlState.HOLD: ControlSource.HOLD,
    ControlState.HUMAN: ControlSource.HUMAN,
    ControlState.POLICY_GRASP: ControlSource.POLICY_GRASP,
    # The human moves the arm, so the step is the human's; the held hand is recorded as the
    # action's hand part and as the hand_held flag of the control events.
    ControlState.GRASP_HELD: ControlSource.HUMAN,
    ControlState.GRASP_HELD_HOLD: ControlSource.HOLD,
    # The same for the copilot's grip: the arm says whose step it is; the hand's own source
    # (the hand policy) is the step's hand part.
    ControlState.HAND_POLICY: ControlSource.HUMAN,
    ControlState.HAND_POLICY_HOLD: ControlSource.HOLD,
    ControlState.POLICY_TASK: ControlSource.POLICY_TASK,
    ControlState.HUMAN_CORRECTION: ControlSource.HUMAN_CORRECTION,
    ControlState.CORRECTION_HOLD: ControlSource.HOLD,
    ControlState.CORRECTION_GRASP: ControlSource.POLICY_GRASP,
    ControlState.CORRECTION_GRASP_HELD: ControlSource.HUMAN_CORRECTION,
    ControlState.CORRECTION_GRASP_HOLD: ControlSource.HOLD,
    # The task policy's own hand-overs record as the task policy's steps (autonomous, not a
    # correction: `protocol.vocabulary.is_correction_step`); the parts name the grasp policy
    # (`AutonomyMode.part_sources`).
    ControlState.POLICY_TASK_GRASP: ControlSource.POLICY_TASK,
    ControlState.POLICY_TASK_GRASP_HELD: ControlSource.POLICY_TASK,
}
LIVENESS_SIGNALS = frozenset({Signal.INPUT_FRESH, Signal.INPUT_STALE, Signal.NO_INPUT,
                              Signal.TRACKING_LOST, Signal.OPERATOR_LEFT})
"""How the worker judged the operator's input at a control step (one of these every step)."""
