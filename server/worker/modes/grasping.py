"""The grasp policy's hand-over as a mode performs it: plan at the hand-over, step each tick.

Shared by the assisted modes (the grasp is the human's whole reason to hand over) and by
``autonomy`` (a correcting human may hand the grasp to it, `server.arbiter.rules`'s
``correction+policy:grasp``), so the two run the same grasp, with the same control event.
"""

from __future__ import annotations

from server.arbiter import ControlState, Signal
from server.worker.assist.controller import AssistController
from server.worker.events import GraspHandOver
from server.worker.messages import OperatorSample
from server.worker.modes.base import ActionResult, Control, ModeError, Proposal
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper


def start_grasp(assist: AssistController, scene: Scene) -> ActionResult:
    """Plan one grasp on the object's cloud near the palm and start it; answers
    ``GRASP_FAILED`` with the reason when none can be planned."""
    result = assist.hand_over(scene.policy_points(), scene.obs, 1.0 / scene.control_hz)
    plan = result.plan
    hand_over = GraspHandOver(
        plan_ms=result.seconds * 1000.0,
        grasp=tuple(float(v) for v in plan.as_vector()) if plan is not None else None,
        plan=plan.details if plan is not None else None)
    if result.failure is not None:
        return ActionResult(Signal.GRASP_FAILED, result.failure, hand_over)
    return ActionResult(hand_over=hand_over)


def watch_grasp_gestures(assist: AssistController, mapper: TeleopMapper, sample: OperatorSample,
                         control: Control, grasping: ControlState, held: ControlState) -> None:
    """The operator's gestures around a grasp: moving the clutched device while the grasp
    policy drives (state `grasping`) takes over; opening the hand while it holds (`held`)
    releases it."""
    if control.state == grasping and assist.takeover_detector.update(
            mapper.device_position(sample), mapper.clutch_wanted(sample)):
        control.raise_signal(Signal.TAKE_OVER_MOTION)
    elif control.state == held and assist.release_detector.update(
            mapper.operator_closure(sample)):
        control.raise_signal(Signal.HAND_RELEASED)


def grasp_step(assist: AssistController, scene: Scene, control: Control, n_arm: int
               ) -> Proposal | None:
    """This tick's grasp action, or None once the grasp is done: its outcome is then raised
    (``GRASP_SUCCEEDED``, or ``GRASP_FAILED`` with the reason), and the arbiter's table gives
    control back, so the caller proposes the next source's targets for this step."""
    tick = assist.policy_step(scene.obs)
    if not tick.done:
        if tick.action is None:
            raise ModeError("the grasp policy went on without an action")
        return Proposal.of(tick.action, n_arm)
    if tick.success:
        control.raise_signal(Signal.GRASP_SUCCEEDED)
    else:
        control.raise_signal(Signal.GRASP_FAILED, tick.reason)
    return None
