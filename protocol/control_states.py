"""The arbiter's states, as every ``control`` event names them (its ``state`` and
``previous_state``): the server's arbiter (`server.arbiter`) moves between them and the clients
(the simulated operator, the bridges) read them, so both spell them with these members.

A state is finer than the `ControlSource` a step records: where authority is split (the human's
arm, a policy's hand) or handed on (the task policy's grasp done by the grasp policy) the state
says so, the source says who holds the robot's authority (`server.arbiter.SOURCE_OF`).
"""

from __future__ import annotations

from enum import StrEnum


class ControlState(StrEnum):
    """The arbiter's states. Each records as one `ControlSource` (`SOURCE_OF`); ``grasp_held``
    is split authority: the human drives the arm while the hand holds the policy's grasp;
    ``human+policy:hand`` too, with the copilot's hand policy gripping (closing, adapting its
    grip to the fingertip forces) instead of a posture held still."""

    HOLD = "hold"
    HUMAN = "human"
    POLICY_GRASP = "policy:grasp"
    GRASP_HELD = "human+grasp_held"
    GRASP_HELD_HOLD = "hold+grasp_held"  # input stopped while the grasp is held
    HAND_POLICY = "human+policy:hand"  # copilot: the human's arm, the hand policy grips
    HAND_POLICY_HOLD = "hold+policy:hand"  # input stopped while the hand policy grips
    POLICY_TASK = "policy:task"
    HUMAN_CORRECTION = "human:correction"
    # Control is the human's (a take-over happened) but their input stopped or never came:
    # the robot holds until they drive or hand back, not until the policy resumes on its own.
    CORRECTION_HOLD = "hold:correction"
    # The correcting human asked for the grasp policy (``request_grasp``): it grasps as in the
    # assisted modes, and on success gives the arm back to the correcting human with the hand
    # holding its grasp (and holding it through an input loss).
    CORRECTION_GRASP = "correction+policy:grasp"
    CORRECTION_GRASP_HELD = "human:correction+grasp_held"
    CORRECTION_GRASP_HOLD = "hold:correction+grasp_held"
    # The task policy hands its own grasp to the grasp policy (its closure head asks to close
    # near the object, `policies.task.grasp_handoff`): the grasp policy drives both parts, then
    # the task policy's arm carries while the hand holds the grasp policy's grip, until the
    # task policy opens its hand. Both are autonomous: no correction, no human step.
    POLICY_TASK_GRASP = "policy:task>policy:grasp"
    POLICY_TASK_GRASP_HELD = "policy:task+grasp_held"


CORRECTION_STATES = frozenset({ControlState.HUMAN_CORRECTION, ControlState.CORRECTION_HOLD,
                               ControlState.CORRECTION_GRASP, ControlState.CORRECTION_GRASP_HELD,
                               ControlState.CORRECTION_GRASP_HOLD})
"""``autonomy``'s states in which control is the correcting human's (whoever moves the robot:
them, or the grasp policy they asked for)."""
AUTONOMOUS_STATES = frozenset({ControlState.POLICY_TASK, ControlState.POLICY_TASK_GRASP,
                               ControlState.POLICY_TASK_GRASP_HELD})
"""``autonomy``'s states in which the task policy has control (its grasp policy driving or
holding too): leaving one for a human is a take-over, with its pre-intervention window."""
