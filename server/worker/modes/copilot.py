"""``copilot``: the operator drives the arm, a force-adaptive hand policy grasps (DexGrasp
Copilot).

Authority is split by body part on every step: the operator's wrist or controller drives the
arm through the clutch and the IK exactly as in teleop (the base class), while the hand is the
hand policy's (`server.worker.copilot.hand.CopilotHand`): open at its open posture until the
operator brings the hand to the object (the proximity rule, `Signal.HAND_AT_OBJECT`) or sends
``request_grasp``; then it closes, adapts its grip to the fingertip forces and holds while the
operator carries; the operator's release (closing and opening their hand or trigger, or
``hand_back``) opens it again. The operator's finger input never moves the fingers: it is read
only for that release gesture.

Where control goes is the arbiter's table (``copilot`` in `server.arbiter.rules`); what the
hand-overs do (``start_hand_grasp`` on entering the grip, ``release_hand`` on leaving it) is
declared there and performed here (`actions`). Every step records its parts' sources (the
arm the human's or a hold's, the hand ``policy:hand``'s), the hand policy's version and, on a
step whose fingertip sensing was unusable, why the hand held its last command.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Self

from protocol import ControlSource, HandStatus, IntentKind
from server.arbiter import SOURCE_OF, Action, ControlState, Signal
from server.worker.copilot.hand import CopilotHand
from server.worker.events import PartSources, PolicyVersions
from server.worker.messages import WorkerConfig
from server.worker.modes.base import DONE, ActionResult, Control, ControlMode, Proposal, StepInput
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper

_INTENT_SIGNALS = {IntentKind.REQUEST_GRASP: Signal.GRASP_REQUESTED,
                   IntentKind.HAND_BACK: Signal.HAND_RELEASED}


class CopilotMode(ControlMode):
    name = "copilot"

    def __init__(self, mapper: TeleopMapper, scene: Scene, hand: CopilotHand) -> None:
        self.hand = hand
        super().__init__(mapper, scene)

    @classmethod
    def create(cls, config: WorkerConfig, mapper: TeleopMapper, scene: Scene) -> Self:
        """Loads the session's hand policy (`PolicyUnavailable` when it cannot load)."""
        from server.worker.copilot.loading import load_hand_policy

        loaded = load_hand_policy(cls.name, config.robot, config.hand_policy,
                                  checkpoint=config.hand_checkpoint, label=config.hand_label)
        return cls(mapper, scene, CopilotHand(loaded))

    # ------------------------------------------------------------------ each step

    def begin_episode(self, camera: dict[str, list[float]]) -> None:
        super().begin_episode(camera)
        self.mapper.hold_hand()  # the operator's fingers never drive the hand (nor retarget)
        self.hand.begin_episode(self.scene.workcell)

    def intent_signal(self, intent: IntentKind) -> Signal | None:
        return _INTENT_SIGNALS.get(intent)

    def raise_signals(self, step: StepInput, control: Control) -> None:
        """The proximity rule (every step, so it re-arms as the hand moves away), and the
        operator's release while the hand policy grips."""
        at_object = self.hand.at_object(self.scene.obs)
        if at_object and control.accepts(Signal.HAND_AT_OBJECT):
            control.raise_signal(Signal.HAND_AT_OBJECT)
        sample = step.fresh_sample
        if (sample is not None and control.state == ControlState.HAND_POLICY
                and self.hand.released(self.mapper.operator_closure(sample))):
            control.raise_signal(Signal.HAND_RELEASED)

    def propose(self, step: StepInput, control: Control) -> Proposal:
        """The human's arm (or a hold) with the hand policy's hand, on the same step. The hand
        is stepped first, so it is stepped once even when the arm's IK fails and the loop
        falls back to `hold`."""
        command = self.hand.step()
        arm = super().propose(step, control)
        return Proposal(arm.arm, command.targets, arm.applied)

    def hold(self) -> Proposal:
        """The arm's last targets; the hand keeps the policy's last command."""
        held = super().hold()
        return Proposal(held.arm, self.hand.targets)

    def annotate(self, control: Control) -> StepAnnotation:
        last = self.hand.last
        return StepAnnotation(policy_version=self.hand.version,
                              hand_reason=last.reason if last is not None else None)

    def part_sources(self, state: ControlState) -> PartSources:
        """The arm is the state's (the human's, or a hold's); the hand is the hand policy's in
        every state, since the operator's fingers never command it: the policy holds it open
        until a grasp, grips, and opens it again."""
        return PartSources(SOURCE_OF[state], ControlSource.POLICY_HAND)

    @property
    def hand_status(self) -> HandStatus:
        """The hand policy's, its phase and grip force: a release lets go of a held object."""
        last = self.hand.last
        return HandStatus(source=ControlSource.POLICY_HAND, phase=self.hand.phase,
                          grip_force=last.grip_force if last is not None else 0.0)

    def versions(self) -> PolicyVersions:
        return PolicyVersions(self.hand.version, None)

    # ------------------------------------------------------------------ hand-over actions

    def actions(self) -> Mapping[Action, Callable[[], ActionResult]]:
        return {**super().actions(), Action.START_HAND_GRASP: self._start_hand_grasp,
                Action.RELEASE_HAND: self._release_hand}

    def _start_hand_grasp(self) -> ActionResult:
        self.hand.grasp()
        return DONE

    def _release_hand(self) -> ActionResult:
        self.hand.release()
        return DONE
