"""The assisted modes: the human drives until the grasp policy takes the grasp over.

Neural Teleop's hand-over (Sec. III): the human approaches; the grasp is handed to the grasp
policy on the operator's ``request_grasp`` (``assist-manual``) or when the switcher's
probability crosses its threshold (``assist-neural``); the policy plans one grasp at the
hand-over and executes it tick by tick; on success the arm goes back to the human while the hand
holds the grasp until the operator opens theirs; a failure, a take-over (button or motion of
the clutched device) or a hold returns control at once, without a jump.

Where control goes is the arbiter's table; what each hand-over does is declared there too
(`server.arbiter.rules.STATE_ACTIONS`) and performed here (`actions`). What this mode adds each
step: the switcher's probability (a label in ``assist-manual``, where it decides nothing), the
operator gestures the current state listens to, the policy's action while it drives, and the
policy's proposal and versions in every recorded step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Self

import numpy as np

from policies.switcher.features import camera_pose_of
from protocol import IntentKind
from server.arbiter import Action, ControlState, Signal
from server.worker.assist.controller import AssistController
from server.worker.events import PolicyVersions
from server.worker.messages import WorkerConfig
from server.worker.metrics import PolicyTimings
from server.worker.modes.base import (
    DONE,
    ActionResult,
    Control,
    ControlMode,
    Proposal,
    StepInput,
)
from server.worker.modes.grasping import grasp_step, start_grasp, watch_grasp_gestures
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper

_INTENT_SIGNALS = {IntentKind.REQUEST_GRASP: Signal.GRASP_REQUESTED,
                   IntentKind.TAKE_OVER: Signal.TAKE_OVER_BUTTON,
                   IntentKind.HAND_BACK: Signal.HAND_RELEASED}


class AssistedMode(ControlMode):
    def __init__(self, mapper: TeleopMapper, scene: Scene, assist: AssistController) -> None:
        self.assist = assist
        self._switch_prob: float | None = None
        super().__init__(mapper, scene)

    @classmethod
    def create(cls, config: WorkerConfig, mapper: TeleopMapper, scene: Scene) -> Self:
        """Loads the mode's checkpoints (`PolicyUnavailable` when they are missing)."""
        from server.worker.assist.loading import load_assist_controller

        assist = load_assist_controller(cls.name, scene.workcell.spec, config.grasp_checkpoint,
                                        config.switcher_checkpoint,
                                        grasp_label=config.grasp_label,
                                        switcher_label=config.switcher_label,
                                        switch_threshold=config.switch_threshold)
        return cls(mapper, scene, assist)

    # ------------------------------------------------------------------ each step

    def begin_episode(self, camera: dict[str, list[float]]) -> None:
        super().begin_episode(camera)
        # A camera-frame switcher must see the cloud from where the camera is now.
        self.assist.reset(camera_pose=camera_pose_of(camera))
        self._switch_prob = None

    def intent_signal(self, intent: IntentKind) -> Signal | None:
        return _INTENT_SIGNALS.get(intent)

    def raise_signals(self, step: StepInput, control: Control) -> None:
        """The switcher (every step), and the operator gestures the current state listens to."""
        assist = self.assist
        decision = assist.switch(self.scene.policy_points(), self.scene.obs,
                                 streaming=control.state == ControlState.HUMAN)
        self._switch_prob = decision.probability if decision is not None else None
        if decision is not None and decision.fire and control.accepts(Signal.SWITCH_FIRED):
            control.raise_signal(Signal.SWITCH_FIRED)
        sample = step.fresh_sample
        if sample is not None:
            watch_grasp_gestures(assist, self.mapper, sample, control,
                                 ControlState.POLICY_GRASP, ControlState.GRASP_HELD)

    def propose(self, step: StepInput, control: Control) -> Proposal:
        """The grasp policy's action while it drives. Once it is done its outcome goes to the
        arbiter, whose table hands control back (judging the operator's input at once), and
        this step is the human's or a hold."""
        if control.policy_drives:
            proposal = grasp_step(self.assist, self.scene, control, self._n_arm)
            if proposal is not None:
                return proposal
        return super().propose(step, control)

    def annotate(self, control: Control) -> StepAnnotation:
        assist = self.assist
        proposal = None
        if assist.plan is not None and control.policy_drives:
            proposal = assist.plan.as_vector()  # the grasp being executed (chosen at hand-over)
        return StepAnnotation(policy_proposal=proposal, switch_prob=self._switch_prob,
                              policy_version=assist.policy_version,
                              switcher_version=assist.switcher_version)

    @property
    def switch_prob(self) -> float | None:
        return self._switch_prob

    def versions(self) -> PolicyVersions:
        detector = self.assist.detector
        return PolicyVersions(self.assist.policy_version, self.assist.switcher_version,
                              detector.threshold if detector is not None else None)

    def timings(self) -> PolicyTimings:
        return PolicyTimings(self.assist.switcher_ms, self.assist.plan_ms)

    # ------------------------------------------------------------------ hand-over actions

    def actions(self) -> Mapping[Action, Callable[[], ActionResult]]:
        return {**super().actions(), Action.START_GRASP: self._start_grasp,
                Action.ADOPT_POLICY_TARGETS: self._adopt_policy_targets,
                Action.STOP_GRASP: self._stop_grasp, Action.REARM_SWITCHER: self._rearm_switcher}

    def _start_grasp(self) -> ActionResult:
        return start_grasp(self.assist, self.scene)

    def _adopt_policy_targets(self) -> ActionResult:
        grasp = self.assist.grasp
        if grasp is not None:
            # Where the arm IS (the policy's command leads it while moving) with the policy's
            # hand, clutch open: the operator's next engage re-anchors at the robot's pose.
            self.mapper.adopt(np.concatenate([self.scene.obs.arm_q, grasp.hand_cmd]))
        return DONE

    def _stop_grasp(self) -> ActionResult:
        self.assist.end_grasp()
        return DONE

    def _rearm_switcher(self) -> ActionResult:
        if self.assist.detector is not None:
            self.assist.detector.reset()
        return DONE


class AssistManualMode(AssistedMode):
    """The operator's ``request_grasp`` hands over; a shipped switcher, when present, only
    labels every step with its probability (its table has no row for SWITCH_FIRED)."""

    name = "assist-manual"


class AssistNeuralMode(AssistedMode):
    """The switcher hands over, at its first probability above the threshold since the episode
    began or the last release (``request_grasp`` works too)."""

    name = "assist-neural"
