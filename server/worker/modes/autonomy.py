"""``autonomy``: the task policy drives arm and hand; the human corrects it and hands back.

Corrective takeover (DexGrasp Copilot's autonomy, ThriftyDAgger's hand-overs). The task policy
(`policies.task.TaskPolicy`) drives both parts (``policy:task``) whenever an operator is
connected to supervise it. Control passes to the operator (``human:correction``) by

- their ``take_over`` intent (``takeover:button``), or moving the clutched device beyond the
  assisted modes' deadzone while the policy runs (``takeover:motion``, `MotionTakeover`);
- a failure detector (``failure:<reason>``, `server.worker.autonomy.detectors`): the object
  dropped, no task progress, a joint limit or a blocked arm (collision), the policy's
  uncertainty over its budget threshold, or a proposal `TaskPolicy.validate` refuses (NaN, out
  of range: ``policy_invalid``; that step holds).

The policy is asked on EVERY step, the operator's too, and its proposal is recorded
(``policy_proposal``: the DAgger label). It is asked in `raise_signals`, before anyone's
targets are chosen, so a detector or an invalid proposal hands over before the step is taken:
the step in which control passes is already the human's (or a hold), at the normal rate; no
hand-over waits for anything. The operator gives control back with ``hand_back``; the policy
restarts (``start_task_policy``: its plans and detectors afresh) from the targets the operator
left in force. An operator handed a robot who never drives it leaves it holding; after
`AutonomyConfig.no_correction_s` the episode ends ``failed`` (``no_correction``).

A correction may hand the grasp to the grasp policy (``request_grasp``), as in the assisted
modes (`server.worker.modes.grasping`): ``correction+policy:grasp`` records ``policy:grasp``; on
success the correcting human has the arm and the hand holds the grasp
(``human:correction+grasp_held``) until they hand back to the task policy or open their hand;
a failure or a take-over gives them the correction back. Its steps belong to the correction
(`storage.dataset_versions`). A session whose grasp policy cannot load runs without it, and
such a request fails (``failure:grasp_unavailable``).

Each take-over also records a ``takeover`` event naming its pre-intervention window (the steps
of the last `AutonomyConfig.pre_intervention_s` before it; docs/protocol.md).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from typing import TYPE_CHECKING, Self

import numpy as np

from policies.switcher.features import camera_pose_of
from policies.task.grasp_handoff import HandoffRule
from protocol import ControlSource, IntentKind
from protocol.vocabulary import EpisodeOutcome, EventKind
from server.arbiter import AUTONOMOUS_STATES, SOURCE_OF, Action, ControlState, Signal, Transition
from server.worker.assist.gestures import MotionTakeover
from server.worker.autonomy.config import DEFAULT_UNCERTAINTY_THRESHOLD, AutonomyConfig
from server.worker.autonomy.detectors import POLICY_INVALID, FailureDetectors
from server.worker.autonomy.loading import LoadedTaskPolicy
from server.worker.autonomy.reload import PolicyReloader
from server.worker.events import PartSources, PolicyVersions
from server.worker.messages import PolicyUpdate, WorkerConfig
from server.worker.modes.base import DONE, ActionResult, Control, ControlMode, Proposal, StepInput
from server.worker.modes.grasping import grasp_step, start_grasp, watch_grasp_gestures
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper

if TYPE_CHECKING:
    from server.worker.assist.controller import AssistController

log = logging.getLogger("tandem.worker")
_INTENT_SIGNALS = {IntentKind.TAKE_OVER: Signal.TAKE_OVER_BUTTON,
                   IntentKind.HAND_BACK: Signal.HAND_BACK,
                   IntentKind.REQUEST_GRASP: Signal.GRASP_REQUESTED}
_TAKEOVER_SIGNALS = frozenset({Signal.TAKE_OVER_BUTTON, Signal.TAKE_OVER_MOTION,
                               Signal.TASK_POLICY_FAILED})
NO_CORRECTION = "no_correction"
GRASP_UNAVAILABLE = "grasp_unavailable"
_WAITING_STATES = frozenset({ControlState.CORRECTION_HOLD, ControlState.CORRECTION_GRASP_HOLD})
_GRASPING_STATES = frozenset({ControlState.CORRECTION_GRASP, ControlState.POLICY_TASK_GRASP})


class AutonomyMode(ControlMode):
    name = "autonomy"

    def __init__(self, mapper: TeleopMapper, scene: Scene, loaded: LoadedTaskPolicy,
                 config: AutonomyConfig | None = None,
                 assist: AssistController | None = None) -> None:
        self.config = config or AutonomyConfig()
        self.assist = assist  # the grasp policy a correction may call (None: not loaded)
        # When the task policy hands its own grasps to it (None: it grasps itself).
        self.handoff = (HandoffRule(scene.workcell.spec)
                        if assist is not None and self.config.grasp_handoff else None)
        self._use(loaded, scene)
        self.reloader = PolicyReloader(self.name, loaded.policy.task, loaded.policy.robot)
        self.motion = MotionTakeover(self.config.takeover_motion_m)
        self._proposal: np.ndarray | None = None  # this step's, valid or not
        self._invalid: str | None = None  # why this step's proposal must not run
        self.uncertainty: float | None = None
        self._in_force: np.ndarray | None = None  # the targets the last step applied
        self._waiting_since: float | None = None  # handed over, nobody drives since then
        self._ended: tuple[EpisodeOutcome, str] | None = None
        super().__init__(mapper, scene)

    @classmethod
    def create(cls, config: WorkerConfig, mapper: TeleopMapper, scene: Scene) -> Self:
        """Loads the session's task policy (`PolicyUnavailable` when it cannot load)."""
        from server.worker.autonomy.loading import load_task_policy

        loaded = load_task_policy(cls.name, config.task, config.robot, config.task_checkpoint,
                                  config.task_label)
        return cls(mapper, scene, loaded, config.autonomy, _correction_grasp(config, scene))

    def _use(self, loaded: LoadedTaskPolicy, scene: Scene) -> None:
        """Run `loaded` (its label on the steps; its threshold unless the config names one)."""
        self.policy = loaded.policy
        self.version = loaded.version
        threshold = self.config.uncertainty_threshold
        if threshold is None:
            threshold = (loaded.threshold if loaded.threshold is not None
                         else DEFAULT_UNCERTAINTY_THRESHOLD)
        self.detectors = FailureDetectors(self.config, scene.workcell.spec, threshold)

    def offer_policy(self, update: PolicyUpdate) -> None:
        if update.kind == "task":
            self.reloader.offer(update)

    # ------------------------------------------------------------------ each step

    def begin_episode(self, camera: dict[str, list[float]]) -> None:
        promoted = self.reloader.take()  # loaded off the loop; swapped only between episodes
        if promoted is not None:
            self._use(promoted, self.scene)
        super().begin_episode(camera)
        obs = self.scene.obs
        self.policy.check_observation(obs)
        self.policy.reset()
        self.detectors.reset(obs)
        self.motion.reset()
        if self.assist is not None:
            self.assist.reset(camera_pose=camera_pose_of(camera))
        if self.handoff is not None:
            self.handoff.reset()
        self._in_force = np.concatenate([obs.arm_q, obs.hand_q]).astype(np.float64)
        self._proposal, self._invalid, self.uncertainty = None, None, None
        self._waiting_since, self._ended = None, None

    def intent_signal(self, intent: IntentKind) -> Signal | None:
        return _INTENT_SIGNALS.get(intent)

    def raise_signals(self, step: StepInput, control: Control) -> None:
        """Ask the policy (every step: the DAgger label), then, while it has control, its
        validity, the failure detectors, the operator's motion, and whether it hands its grasp
        over or lets a held one go; while the human has the robot but does not drive it, how
        long that has lasted."""
        obs = self.scene.obs
        self._query()
        state = control.state
        if state in AUTONOMOUS_STATES:
            sample = step.fresh_sample
            reason = None
            if state != ControlState.POLICY_TASK_GRASP:
                # While the grasp policy grasps, the task policy's detectors wait: the grasp
                # moves as no task policy would (its own outcome ends it).
                # What the scene shows first (the arm at a limit also makes the policy's next
                # target a jump from it): the reason an operator can act on.
                reason = (self.detectors.update(obs, self._arm_in_force(),
                                                self.uncertainty or 0.0)
                          if self.config.detectors else None)
                if reason is None and self._invalid is not None:
                    reason = POLICY_INVALID
            if reason is not None:
                control.raise_signal(Signal.TASK_POLICY_FAILED, reason)
            elif sample is not None and self.motion.update(
                    self.mapper.device_position(sample), self.mapper.clutch_wanted(sample)):
                control.raise_signal(Signal.TAKE_OVER_MOTION)
            else:
                self._watch_handoff(state, control)
        else:
            self.motion.reset()
            self._watch_correction_grasp(step, control)
        self._watch_correction(control.state, obs.sim_time)

    def _watch_handoff(self, state: ControlState, control: Control) -> None:
        """The task policy handing its grasp over (`HandoffRule.wants_grasp`) or, carrying,
        letting the held grasp go (`HandoffRule.wants_release`)."""
        rule = self.handoff
        if rule is None or self._proposal is None:
            return
        closure = self.policy.last_closure
        if state == ControlState.POLICY_TASK:
            if rule.wants_grasp(self.scene.obs, self.scene.policy_points, closure):
                control.raise_signal(Signal.SWITCH_FIRED)
        elif state == ControlState.POLICY_TASK_GRASP_HELD:
            held = self.mapper.held_hand
            if held is not None and rule.wants_release(self._proposal[self._n_arm:], held,
                                                       closure):
                control.raise_signal(Signal.HAND_RELEASED)

    def _query(self) -> None:
        from policies.errors import PolicyError

        policy = self.policy
        points = self.scene.policy_points() if policy.ensemble.spec.uses_points else None
        try:
            proposed = policy.act(self.scene.obs, points, self._in_force)
        except (PolicyError, ValueError) as exc:
            # No action to run (the cloud not seen yet; the geometry refusing an input):
            # invalid, like the NaN action `TaskPolicy.act` proposes for a non-finite network
            # output, never a crash.
            self._proposal, self.uncertainty = None, None
            self._invalid = f"{type(exc).__name__}: {exc}"
            return
        self._proposal, self.uncertainty = proposed.action, proposed.uncertainty
        self._invalid = policy.validate(proposed.action, self.scene.obs.arm_q)

    def _arm_in_force(self) -> np.ndarray:
        assert self._in_force is not None
        return self._in_force[:self._n_arm]

    def _watch_correction_grasp(self, step: StepInput, control: Control) -> None:
        """A correction's grasp: the clutched device moving takes it back; once it holds, the
        operator's open hand releases it."""
        sample = step.fresh_sample
        if sample is not None and self.assist is not None:
            watch_grasp_gestures(self.assist, self.mapper, sample, control,
                                 ControlState.CORRECTION_GRASP,
                                 ControlState.CORRECTION_GRASP_HELD)

    def _watch_correction(self, state: ControlState, now: float) -> None:
        if state not in _WAITING_STATES:
            self._waiting_since = None
        elif self._waiting_since is None:
            self._waiting_since = now
        elif now - self._waiting_since >= self.config.no_correction_s:
            self._ended = (EpisodeOutcome.FAILED, NO_CORRECTION)

    def propose(self, step: StepInput, control: Control) -> Proposal:
        """The policy's proposal while it has control (validated in `raise_signals`, which
        handed over otherwise): the grasp policy's while it grasps, the task policy's arm with
        the held hand while it carries; else the human's input or a hold."""
        proposal = None
        if control.state in _GRASPING_STATES and self.assist is not None:
            # None once the grasp is done: its outcome moved control on, within this step.
            grasping = control.state
            proposal = grasp_step(self.assist, self.scene, control, self._n_arm)
            if (proposal is None and self.handoff is not None
                    and grasping == ControlState.POLICY_TASK_GRASP
                    and control.state == ControlState.POLICY_TASK):
                self.handoff.grasp_failed()  # its grasp ran and failed: regrasp if still near
        if proposal is None and self._proposal is not None and self._invalid is None:
            if control.state == ControlState.POLICY_TASK:
                proposal = Proposal.of(self._proposal.copy(), self._n_arm)
            elif control.state == ControlState.POLICY_TASK_GRASP_HELD:
                held = self.mapper.held_hand
                if held is not None:
                    proposal = Proposal(self._proposal[:self._n_arm].copy(), held)
        if proposal is None:
            proposal = super().propose(step, control)
        self._in_force = proposal.action
        return proposal

    def hold(self) -> Proposal:
        held = super().hold()
        self._in_force = held.action
        return held

    def annotate(self, control: Control) -> StepAnnotation:
        proposal = self._proposal
        finite = proposal is not None and bool(np.all(np.isfinite(proposal)))
        uncertain = self.uncertainty is not None and bool(np.isfinite(self.uncertainty))
        return StepAnnotation(policy_proposal=proposal.copy() if finite and proposal is not None
                              else None, policy_version=self.version,
                              policy_uncertainty=self.uncertainty if uncertain else None)

    def episode_outcome(self) -> tuple[EpisodeOutcome, str] | None:
        return self._ended

    def transition_events(self, transition: Transition, step: int
                          ) -> Sequence[tuple[EventKind, dict[str, object]]]:
        """A take-over's ``takeover`` event: the step control passed at (the first that is
        not the policy's) and its pre-intervention window, ``[window_start_step, step)``."""
        if (transition.previous_state not in AUTONOMOUS_STATES
                or transition.signal not in _TAKEOVER_SIGNALS):
            return ()
        window = int(round(self.config.pre_intervention_s * self.scene.control_hz))
        finite = self.uncertainty is not None and bool(np.isfinite(self.uncertainty))
        uncertainty = self.uncertainty if finite else None  # payloads are JSON: no NaN
        return ((EventKind.TAKEOVER, {"step": step, "window_start_step": max(0, step - window),
                                  "window_s": self.config.pre_intervention_s,
                                  "trigger": transition.trigger,
                                  "uncertainty": uncertainty}),)

    def part_sources(self, state: ControlState) -> PartSources:
        """The task policy's own grasp hand-over names the grasp policy's parts under the task
        policy's authority: both while it grasps, the hand while the task policy carries."""
        if state == ControlState.POLICY_TASK_GRASP:
            return PartSources.whole(ControlSource.POLICY_GRASP)
        if state == ControlState.POLICY_TASK_GRASP_HELD:
            return PartSources(SOURCE_OF[state], ControlSource.POLICY_GRASP)
        return super().part_sources(state)

    def versions(self) -> PolicyVersions:
        """The task policy's; the grasp policy's while a grasp runs, a correction's or the task
        policy's own (the segment it drives names it)."""
        if self.assist is not None and self.assist.grasp is not None:
            return PolicyVersions(self.assist.policy_version, None)
        return PolicyVersions(self.version, None)

    # ------------------------------------------------------------------ hand-over actions

    def actions(self) -> Mapping[Action, Callable[[], ActionResult]]:
        return {**super().actions(), Action.START_TASK_POLICY: self._start_task_policy,
                Action.ADOPT_POLICY_TARGETS: self._adopt_policy_targets,
                Action.START_GRASP: self._start_grasp, Action.STOP_GRASP: self._stop_grasp}

    def _start_task_policy(self) -> ActionResult:
        # From the targets in force (the human's last, at a hand-back): no old plan survives.
        self.policy.reset()
        self.detectors.reset(self.scene.obs)
        self.motion.reset()
        return DONE

    def _adopt_policy_targets(self) -> ActionResult:
        # Where the arm IS with the policy's last hand, clutch open: the operator's engage
        # re-anchors on the robot's pose, and a hold holds here.
        hand = (self._in_force[self._n_arm:] if self._in_force is not None
                else self.scene.obs.hand_q)
        self.mapper.adopt(np.concatenate([self.scene.obs.arm_q, hand]))
        return DONE

    def _start_grasp(self) -> ActionResult:
        if self.assist is None:
            return ActionResult(Signal.GRASP_FAILED, GRASP_UNAVAILABLE)
        return start_grasp(self.assist, self.scene)

    def _stop_grasp(self) -> ActionResult:
        if self.assist is not None:
            self.assist.end_grasp()
        return DONE


def _correction_grasp(config: WorkerConfig, scene: Scene) -> AssistController | None:
    """The grasp policy for corrections, or None (logged) when this robot has none or its
    checkpoint cannot load: the session runs without it."""
    from server.worker.assist.loading import PolicyUnavailable, load_assist_controller

    try:
        return load_assist_controller(AutonomyMode.name, scene.workcell.spec,
                                      config.grasp_checkpoint, grasp_label=config.grasp_label)
    except PolicyUnavailable as exc:
        log.warning("autonomy without a correction grasp: %s", exc)
        return None
