"""`GraspHandoff`: the task policy hands its grasp to the grasp policy, then carries on.

A task policy trained on a few dozen demonstrations reaches and carries well but grasps badly:
the grasp is the shortest phase of an episode and the one whose geometry varies most with the
object (flat hulls, lying cylinders), so it has the fewest steps to learn from. The grasp policy
(`policies.grasp`) is trained on grasps alone. Autonomy composes the two, as the assisted modes
compose an operator's reach with the grasp policy's grasp:

- **task**: the task policy drives arm and hand;
- **grasp**: once the task policy wants to close its hand (its closure head, `last_closure`,
  above `HandoffConfig.closure`) with the palm within `reach_m` of the object's cloud, the grasp
  policy plans a grasp near the palm (`GraspPolicy.propose`, the candidate nearest the palm) and
  executes it (`GraspRun`: approach, close, lift), one action per step;
- **held**: after a lift the task policy drives the arm again, carrying, while the hand holds
  the grasp policy's grip, until the task policy wants to open (closure below
  `release_closure`, or the hand it proposes opened below `release_openness` of the grip): the
  hand is the task policy's again, and the object is released where the task policy releases
  it.

A grasp that fails (nothing to plan, not lifted, IK failure) gives the task policy the robot
back at once. One that ran and failed is handed over again on the next step while the palm is
within `regrasp_reach_m` (the task policy, handed back a lifted open hand beside an object it
never saw lifted, hovers rather than reaching again); otherwise the task policy may hand over
again after its hand has opened; at most `max_attempts` times an episode. `HandoffRule` is the
decision alone, shared by `GraspHandoff` here (evaluation, `policies.task.evaluation`) and by
sessions (`server.worker.modes.autonomy`, which run the grasp through the assisted modes'
controller), so a figure measured in process is what a session runs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING

import numpy as np
import torch

from policies.errors import NoFeasibleGraspError, PolicyInputError
from policies.geometry import pose7_to_matrix
from policies.grasp.executor import GraspExecutor
from policies.grasp.stepper import GraspRun
from sim.errors import SimError
from sim.teleop.ik import ArmIK

if TYPE_CHECKING:
    from policies.grasp.policy import GraspPolicy
    from sim.robots.specs import RobotSpec
    from sim.workcell import Observation


class HandoffPhase(StrEnum):
    TASK = "task"  # the task policy drives arm and hand
    GRASP = "grasp"  # the grasp policy drives arm and hand
    HELD = "held"  # the task policy's arm, the grasp policy's grip


@dataclass(frozen=True)
class HandoffConfig:
    closure: float = 0.5  # the task policy's closure probability that asks for a grasp
    release_closure: float = 0.5  # ... and below which, holding, it lets go
    release_openness: float = 0.7  # or: its proposed hand flexed less than this share of the grip
    reach_m: float = 0.10  # palm to the cloud's nearest point, at most, to hand over
    max_attempts: int = 3  # grasp hand-overs an episode
    regrasp_reach_m: float = 0.30  # after a grasp that ran and failed: hand over again at once
    # if the palm is this near (the task policy, given back a lifted, open hand beside an
    # object it never saw lifted, hovers rather than reaches again)
    samples: int = 128  # CVAE grasp samples a plan draws
    grasp_timeout_steps: int = 240  # 12 s at 20 Hz

    def __post_init__(self) -> None:
        if not all(0.0 < x < 1.0 for x in (self.closure, self.release_closure,
                                            self.release_openness)):
            raise PolicyInputError(f"closure thresholds must lie in (0, 1): {self}")
        if (self.reach_m <= 0.0 or self.regrasp_reach_m < 0.0 or self.max_attempts < 0
                or self.samples < 1):
            raise PolicyInputError(f"reach, attempts and samples must be positive: {self}")


@dataclass(frozen=True)
class HandoffStep:
    """What the handoff does on one step."""

    action: np.ndarray | None  # the action to apply instead of the task policy's; None: its own
    phase: HandoffPhase  # who drives the step the action is for
    event: str | None = None  # "grasp_started" | "grasp_succeeded" | "grasp_failed:<why>" |
    # "released": what changed on this step


class HandoffRule:
    """When the task policy hands its grasp over, and when, holding, it lets go: the decision
    alone, shared by the in-process `GraspHandoff` and by sessions (which run the grasp through
    the assisted modes' controller, `server.worker.modes.autonomy`), so both decide alike."""

    def __init__(self, spec: RobotSpec, config: HandoffConfig | None = None) -> None:
        self.spec = spec
        self.config = config or HandoffConfig()
        self.attempts = 0
        self._armed = True  # may hand over (the hand has opened since the last attempt)
        self._regrasp = False  # the last grasp ran and failed: try again at once if near

    def reset(self) -> None:
        self.attempts, self._armed, self._regrasp = 0, True, False

    def grasp_failed(self) -> None:
        """The grasp policy's grasp ran and failed (not a grasp that could not be planned):
        the next `wants_grasp` hands over again, whatever the closure head says, if the palm
        is within `regrasp_reach_m` and attempts are left."""
        self._regrasp = True

    def wants_grasp(self, obs: Observation, look: Callable[[], np.ndarray | None],
                    closure: float | None) -> bool:
        """Whether the task policy, driving, hands its grasp over this step: it wants to close
        its hand (`closure` above the threshold) near the object (`look`: its cloud, None if
        never seen; asked only then), has opened its hand since its last attempt, and has
        attempts left; or the last grasp failed and the palm is still near (`grasp_failed`).
        True counts an attempt."""
        cfg = self.config
        if self._regrasp:
            self._regrasp = False
            if self._within(obs, look, cfg.regrasp_reach_m):
                return self._attempt()
        if closure is None or closure <= cfg.closure:
            self._armed = True
            return False
        return self._armed and self._within(obs, look, cfg.reach_m) and self._attempt()

    def _within(self, obs: Observation, look: Callable[[], np.ndarray | None],
                reach_m: float) -> bool:
        if self.attempts >= self.config.max_attempts:
            return False
        points = look()
        return points is not None and len(points) > 0 and _palm_distance(obs, points) <= reach_m

    def _attempt(self) -> bool:
        self.attempts += 1
        self._armed = False
        return True

    def wants_release(self, hand: np.ndarray, held: np.ndarray, closure: float | None
                      ) -> bool:
        """Whether the task policy, carrying with `held` (hand targets) in its hand, lets go:
        its closure head below `release_closure`, or the `hand` it proposes opened below
        `release_openness` of the grip (`openness`)."""
        cfg = self.config
        return ((closure is not None and closure < cfg.release_closure)
                or self.openness(hand, held) < cfg.release_openness)

    def openness(self, hand: np.ndarray, held: np.ndarray) -> float:
        """How far `hand` (targets) is flexed from the open hand, as a share of the held grip
        `held`'s flexion: the median over the joints the grip flexes (by more than 0.2 rad).
        The closure head alone does not say "let go" while the hand is held: it follows the
        hand it sees closed, while the hand the policy proposes opens as over its
        demonstrations' releases."""
        rest = np.asarray(self.spec.rest_hand_q, dtype=np.float64)
        grip = np.abs(np.asarray(held, dtype=np.float64) - rest)
        flexed = grip > 0.2
        if not flexed.any():
            return 1.0
        return float(np.median(np.abs(np.asarray(hand) - rest)[flexed] / grip[flexed]))


def _palm_distance(obs: Observation, points: np.ndarray) -> float:
    palm = np.asarray(obs.ee_pose[:3], dtype=np.float64)
    return float(np.min(np.linalg.norm(np.asarray(points)[:, :3] - palm, axis=1)))


class GraspHandoff:
    """One robot's grasp hand-over in process (`HandoffRule` deciding, `GraspRun` grasping);
    `reset` each episode, `step` once per control step."""

    def __init__(self, grasp_policy: GraspPolicy, spec: RobotSpec,
                 config: HandoffConfig | None = None) -> None:
        self.grasp_policy = grasp_policy
        self.spec = spec
        self.rule = HandoffRule(spec, config)
        self.config = self.rule.config
        self.ik = ArmIK(spec)
        self._executor = GraspExecutor.for_planning(spec, ik=self.ik)
        self.phase = HandoffPhase.TASK
        self._run: GraspRun | None = None
        self._held_hand: np.ndarray | None = None
        self._grip: np.ndarray | None = None  # the running grasp's last hand target
        self._generator: torch.Generator | None = None

    @property
    def version(self) -> str:
        return self.grasp_policy.version

    @property
    def attempts(self) -> int:
        return self.rule.attempts

    def reset(self, seed: int | None = None) -> None:
        """A new episode; `seed` fixes the grasp policy's samples for it (an evaluation
        repeats), None leaves them to torch's global generator."""
        self.phase = HandoffPhase.TASK
        self.rule.reset()
        self._run, self._held_hand = None, None
        self._generator = None if seed is None else torch.Generator().manual_seed(int(seed))

    def step(self, obs: Observation, points: np.ndarray | None, proposal: np.ndarray,
             closure: float | None) -> HandoffStep:
        """This step's action given the task policy's `proposal` (arm then hand) and closure
        probability; `points` is the target's cloud this step (None: not seen)."""
        if self.phase == HandoffPhase.HELD:
            assert self._held_hand is not None
            n_arm = len(proposal) - len(self._held_hand)
            if self.rule.wants_release(proposal[n_arm:], self._held_hand, closure):
                self.phase, self._held_hand = HandoffPhase.TASK, None
                return HandoffStep(None, HandoffPhase.TASK, "released")
            return HandoffStep(np.concatenate([proposal[:n_arm], self._held_hand]),
                               HandoffPhase.HELD)
        if self.phase == HandoffPhase.GRASP:
            return self._grasp_step(obs, proposal)
        if not self.rule.wants_grasp(obs, lambda: points, closure):
            return HandoffStep(None, HandoffPhase.TASK)
        assert points is not None
        return self._start(obs, points, proposal)

    def _start(self, obs: Observation, points: np.ndarray, task_proposal: np.ndarray
               ) -> HandoffStep:
        try:
            proposal = self.grasp_policy.propose(np.asarray(points, dtype=np.float64),
                                                 pose7_to_matrix(obs.ee_pose),
                                                 k=self.config.samples, arm_q=obs.arm_q,
                                                 generator=self._generator)
        except NoFeasibleGraspError:
            return HandoffStep(None, HandoffPhase.TASK, "grasp_failed:no_candidate")
        except PolicyInputError:
            return HandoffStep(None, HandoffPhase.TASK, "grasp_failed:bad_input")
        self._run = GraspRun(self._executor, proposal.grasp, obs, obs.target_object, ik=self.ik)
        self._grip = None
        self.phase = HandoffPhase.GRASP
        step = self._grasp_step(obs, task_proposal)
        return HandoffStep(step.action, step.phase, step.event or "grasp_started")

    def _grasp_step(self, obs: Observation, task_proposal: np.ndarray) -> HandoffStep:
        run = self._run
        assert run is not None
        failure = None
        if run.steps >= self.config.grasp_timeout_steps:
            failure = "timeout"
        else:
            try:
                action = run.action(obs)
            except SimError:
                action, failure = None, "ik_failed"
            if action is not None:
                self._grip = action[len(run.command):].copy()
                return HandoffStep(action, HandoffPhase.GRASP)
        if failure is None:
            outcome = run.judge(obs)
            if outcome.success:
                self._held_hand = (self._grip if self._grip is not None
                                   else np.asarray(obs.hand_q, dtype=np.float64).copy())
                self.phase, self._run = HandoffPhase.HELD, None
                n_arm = len(task_proposal) - len(self._held_hand)
                return HandoffStep(np.concatenate([task_proposal[:n_arm], self._held_hand]),
                                   HandoffPhase.HELD, "grasp_succeeded")
            failure = outcome.reason
        self.phase, self._run = HandoffPhase.TASK, None
        self.rule.grasp_failed()
        return HandoffStep(None, HandoffPhase.TASK, f"grasp_failed:{failure}")


def load_grasp_handoff(grasp_checkpoint: str | None, robot: str,
                       config: HandoffConfig | None = None) -> GraspHandoff:
    """A handoff around the grasp checkpoint (None: the shipped one) for `robot`."""
    from policies.grasp.policy import GraspPolicy
    from sim.robots.specs import get_robot_spec

    return GraspHandoff(GraspPolicy.load(grasp_checkpoint, robot=robot), get_robot_spec(robot),
                        config)
