"""The contract between the session loop and a control mode.

Each control step the loop (`server.worker.runtime`) judges the operator's input, then asks the
session's mode, in this order:

1. `raise_signals`: what the mode observed that the arbiter must hear (the switcher fired, the
   operator's gesture took over, ...), raised through `Control.raise_signal`;
2. `propose`: the arm's and the hand's joint targets for this step (`Proposal`), and whose
   input they apply;
3. `annotate`: what the step's record adds (the policy's proposal, the switch probability, the
   policy versions).

Who produced each part's command is `part_sources`, a function of the arbiter's state: the
parts change only with a transition, which is announced, so the index's live segments split
where the recording's runs do.

Between steps the arbiter's transitions ask the mode to `perform` the hand-over actions its
table declares (`server.arbiter.rules.STATE_ACTIONS`). The base class is the human's side
every mode shares: the human's input through the teleop mapping, holding still, and the
clutch and hand actions. A new mode is one small subclass: its name (which selects its arbiter
table), how it is built (`create`, which loads its policies), and what it adds.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar, Protocol, Self

import numpy as np

from protocol import HandStatus, IntentKind
from protocol.vocabulary import EpisodeOutcome, EventKind
from server.arbiter import SOURCE_OF, Action, ControlState, Signal, Transition
from server.errors import ServerError
from server.worker.events import GraspHandOver, PartSources, PolicyVersions
from server.worker.messages import OperatorSample, PolicyUpdate, WorkerConfig
from server.worker.metrics import PolicyTimings
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper

log = logging.getLogger("tandem.worker")


class ModeError(ServerError):
    """A mode asked to perform an action its table declares but it does not implement."""


class Control(Protocol):
    """What a mode sees of the arbiter, and how it raises signals into it."""

    @property
    def state(self) -> ControlState: ...
    @property
    def human_drives(self) -> bool: ...
    @property
    def policy_drives(self) -> bool: ...
    def accepts(self, signal: Signal) -> bool: ...
    def raise_signal(self, signal: Signal, reason: str | None = None) -> None: ...


@dataclass(frozen=True)
class StepInput:
    """What a control step hands the mode: the latest operator sample and how it was judged."""

    sample: OperatorSample | None
    liveness: Signal

    @property
    def fresh_sample(self) -> OperatorSample | None:
        """The sample if it is fresh (gestures are read from fresh input only)."""
        return self.sample if self.liveness == Signal.INPUT_FRESH else None


@dataclass(frozen=True)
class Proposal:
    """The joint targets a mode proposes for this step, and the operator sample they apply
    (None: nobody's input, e.g. a hold or a policy)."""

    arm: np.ndarray
    hand: np.ndarray
    applied: OperatorSample | None = None

    @classmethod
    def of(cls, action: np.ndarray, n_arm: int, applied: OperatorSample | None = None
           ) -> Proposal:
        return cls(action[:n_arm], action[n_arm:], applied)

    @property
    def action(self) -> np.ndarray:
        """The ``pd_joint_pos`` action: arm targets, then hand targets."""
        return np.concatenate([self.arm, self.hand])


@dataclass(frozen=True)
class ActionResult:
    """What performing an action reports: a signal for the arbiter to handle next (listed in
    `server.arbiter.ACTION_ANSWERS`), and the grasp it planned, for the control event."""

    answer: Signal | None = None
    reason: str | None = None
    hand_over: GraspHandOver | None = None


DONE = ActionResult()


class ControlMode:
    name: ClassVar[str]
    """The session mode this class runs; it selects the arbiter's table (`MODE_RULES`)."""

    def __init__(self, mapper: TeleopMapper, scene: Scene) -> None:
        self.mapper = mapper
        self.scene = scene
        self._n_arm = len(mapper.spec.arm_joint_names)
        self._actions: Mapping[Action, Callable[[], ActionResult]] = self.actions()

    @classmethod
    def create(cls, config: WorkerConfig, mapper: TeleopMapper, scene: Scene) -> Self:
        """The mode of a session, with whatever it loads (policies) loaded."""
        return cls(mapper, scene)

    # ------------------------------------------------------------------ each step

    def begin_episode(self, camera: dict[str, list[float]]) -> None:
        """A new episode: command the measured joints, open the clutch. `camera`: where the
        depth camera is this episode, in the base frame."""
        obs = self.scene.obs
        self.mapper.reset(obs.arm_q, obs.hand_q)

    def begin_branch(self, camera: dict[str, list[float]], command: np.ndarray) -> None:
        """A branch a rewind started, its scene restored: a new episode's start, holding
        `command`, the joint targets that were in force at that moment (not the measured
        joints: a hand closed on an object keeps its grip)."""
        self.begin_episode(camera)
        self.mapper.adopt(command)
        self.hold()  # a mode that tracks the targets in force (autonomy) takes them from here

    def intent_signal(self, intent: IntentKind) -> Signal | None:
        """The arbiter signal an operator's mode intent (request_grasp, take_over, hand_back)
        raises in this mode; None: the mode has no use for it."""
        return None

    def raise_signals(self, step: StepInput, control: Control) -> None:
        """Raise what the mode observed this step (nothing, for the human alone)."""

    def propose(self, step: StepInput, control: Control) -> Proposal:
        """The human's input through the teleop mapping while they drive, else a hold. Raises
        the mapping's `SimError` (e.g. no IK solution) for the loop to hold and report."""
        if control.human_drives and step.sample is not None:
            return Proposal.of(self.mapper.apply(step.sample), self._n_arm, step.sample)
        return self.hold()

    def hold(self) -> Proposal:
        """The last targets again: the robot holds still (physics goes on)."""
        return Proposal.of(self.mapper.hold(), self._n_arm)

    def annotate(self, control: Control) -> StepAnnotation:
        return StepAnnotation()

    def part_sources(self, state: ControlState) -> PartSources:
        """Who produces the arm's and the hand's commands while the arbiter is in ``state``
        (recorded on every step, announced with every transition): here both are the state's
        overall source (`SOURCE_OF`). A mode that splits the robot overrides it (the copilot:
        the human's arm, ``policy:hand``'s hand). It must depend on ``state`` alone: the loop
        asks it once per transition, and the steps until the next one record that answer."""
        return PartSources.whole(SOURCE_OF[state])

    @property
    def switch_prob(self) -> float | None:
        """The switcher's probability this step, for the state message (None: no switcher)."""
        return None

    @property
    def hand_status(self) -> HandStatus | None:
        """The state message's ``hand``: set by a mode whose hand a hand policy drives (the
        copilot), so the operator sees who has the hand and how hard it grips."""
        return None

    def episode_outcome(self) -> tuple[EpisodeOutcome, str] | None:
        """How the mode ends the episode after this step, with the reason (None: it goes on;
        the task's own verdict and time limit are the loop's)."""
        return None

    def transition_events(self, transition: Transition, step: int
                          ) -> Sequence[tuple[EventKind, dict[str, object]]]:
        """Events the recording gets at a transition besides its ``control`` event (kind,
        payload); `step`: the index of the first step after it."""
        return ()

    def versions(self) -> PolicyVersions | None:
        """The policies deciding in this mode, for its events (None: no policy)."""
        return None

    def offer_policy(self, update: PolicyUpdate) -> None:
        """A newly promoted version of one of this mode's policies: a mode that reloads loads
        it off the loop and runs it from its next `begin_episode`; the others keep theirs."""
        log.info("mode %s does not reload policies; %s is for new sessions", self.name,
                 update.label)

    def timings(self) -> PolicyTimings | None:
        return None

    # ------------------------------------------------------------------ hand-over actions

    def actions(self) -> Mapping[Action, Callable[[], ActionResult]]:
        """How this mode performs each action its arbiter table declares."""
        return {Action.OPEN_CLUTCH: self._open_clutch, Action.HOLD_HAND: self._hold_hand,
                Action.FREE_HAND: self._free_hand}

    def perform(self, action: Action) -> ActionResult:
        try:
            perform = self._actions[action]
        except KeyError:
            raise ModeError(f"mode {self.name!r} cannot {action.value}") from None
        return perform()

    def _open_clutch(self) -> ActionResult:
        self.mapper.open_clutch()  # the latch stays: it re-engages when input returns
        return DONE

    def _hold_hand(self) -> ActionResult:
        self.mapper.hold_hand()
        return DONE

    def _free_hand(self) -> ActionResult:
        self.mapper.free_hand()
        return DONE
