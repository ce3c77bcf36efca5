"""The simulated corrector: how a person supervises ``autonomy`` and corrects the task policy.

In ``autonomy`` the task policy drives arm and hand while the operator watches. A person told
this keeps their hand still on the device (a clutched device moving 5 cm takes over by motion)
and steps in in two ways:

- **handed over**: a failure detector gave them the robot (the server announces a ``control``
  change out of ``policy:task`` with a ``failure:<reason>`` trigger, and the page shows it);
  they notice it a reaction delay later;
- **their own judgement**, while the policy drives: it *heads away* from where they would go
  (before the grasp the end effector moves away from the object, after it the object moves
  away from the box, by `CorrectorHabits.away_m` within `CorrectorHabits.away_window_s`), or
  *the grasp is not happening* (the policy has driven `CorrectorHabits.grasp_patience_s`
  without the object coming up); they press "take over" (``take_over``). Once the policy
  has let go of the object inside the box they judge nothing: a hand rising from a placed
  object is not heading away.

The correction is their teleoperation, with the skill of their preset (the same reaches,
aims, mistakes and retries as in ``teleop``: `plans.teleop_grasp`, `plans.place`). If the
robot holds the object when they get it, they close their own hand to match before engaging
(else the hand would open with theirs) and carry it to the box themselves. Otherwise they open
the hand, lift clear, and grasp; with the object up they let go of the clutch and hand back
(``hand_back``) so the policy carries on from there: the correction is the grasp. With
`CorrectorHabits.grasp_assist` they grasp as an ``assist-manual`` operator does, handing the
grasp to the grasp policy (``request_grasp``, `assisted.grasp_by_request`), and after
`AssistHabits.policy_requests` failures in an episode grasp by teleoperation. After
`CorrectorHabits.hand_backs` hand-backs they stop trusting the policy for this episode and
finish the task themselves. What they see is the server's state, late by their reaction delay;
they never read the simulator.

`CORRECTORS` holds the two presets (``expert``, ``novice``: the skill presets' names), each also
as ``<name>-teleop``, teleoperating every correction's grasp; a
``never`` watcher (`NEVER`) never takes over, for an evaluation's interventions-off arm.
"""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from clients.sim_operator.assisted import AssistHabits, grasp_by_request
from clients.sim_operator.control import ControlChange, ControlLog
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import GraspStrategy
from clients.sim_operator.plans import PlanReport, TaskLayout, hand_posture, place, teleop_grasp
from clients.sim_operator.runtime import OperatorRuntime
from protocol import ControlSource, IntentKind
from protocol.control_states import AUTONOMOUS_STATES, CORRECTION_STATES, ControlState
from protocol.vocabulary import AUTONOMY_MODE

log = logging.getLogger(__name__)

AUTONOMY = AUTONOMY_MODE
HELD_LIFT_M = 0.03  # the object this far above where it rested, near the hand: the robot holds it
HELD_NEAR_M = 0.12
OVER_BOX_M = 0.05  # the object this near the box's centre (horizontally): lowering, not carrying
IN_BOX_M = 0.07  # let go this near the box's centre (inside its walls): placed, settling
CLEAR_M = 0.05  # how far a person lifts the open hand off the object before aiming again
HAND_OVER_WAIT_S = 2.0  # after pressing "take over", how long before pressing again


@dataclass(frozen=True)
class CorrectorHabits:
    """When a person watching the task policy steps in, and how far they trust it after."""

    name: str = "expert"
    skill: str = "expert"
    """The skill preset (`clients.sim_operator.skill`) the person moves with."""
    takes_over: bool = True
    """False: a watcher who never steps in, not even when handed the robot."""
    judge: bool = True
    """Take over on one's own judgement too, not only when a detector hands over."""
    away_window_s: float = 1.5
    """How long a person watches the policy head away before concluding it is wrong."""
    away_m: float = 0.05
    """How much farther (hand from the object before the grasp, object from the box after)
    it must get within that window."""
    grasp_patience_s: float = 12.0
    """How long the policy may drive without the object coming up before they step in."""
    carry_patience_s: float = 8.0
    """How long a carry may go without bringing the object `carry_gain_m` nearer the box
    before they step in (a robot crawling towards the box, a few cm in 10 s, outlasts the
    episode and the server's no-progress detector, whose bar is lower)."""
    carry_gain_m: float = 0.05
    hand_backs: int = 1
    """Hand-backs per episode; after that many, a correction finishes the task itself."""
    grasp_assist: bool = True
    """Grasp by handing the grasp to the grasp policy, as in ``assist-manual`` (a person told
    the mode has a grasp button uses it), until it has failed `AssistHabits.policy_requests`
    times this episode; False: every correction's grasp is teleoperated."""

    def __post_init__(self) -> None:
        if min(self.away_window_s, self.away_m, self.grasp_patience_s, self.carry_patience_s,
               self.carry_gain_m) <= 0:
            raise SimOperatorError("corrector windows and distances must be > 0")
        if self.hand_backs < 0:
            raise SimOperatorError("hand_backs must be >= 0")


EXPERT = CorrectorHabits()
NOVICE = CorrectorHabits(name="novice", skill="novice", away_window_s=2.5, away_m=0.08,
                         grasp_patience_s=18.0, carry_patience_s=12.0, hand_backs=1)
NEVER = CorrectorHabits(name="never", takes_over=False, judge=False)
# The same people grasping every correction by teleoperation (as before the grasp policy could
# be called from a correction): the comparison arm for what handing the grasp over changes.
EXPERT_TELEOP = replace(EXPERT, name="expert-teleop", grasp_assist=False)
NOVICE_TELEOP = replace(NOVICE, name="novice-teleop", grasp_assist=False)
ASSIST = AssistHabits()  # how a correction's grasp is handed over: as in assist-manual
CORRECTORS: dict[str, CorrectorHabits] = {
    c.name: c for c in (EXPERT, NOVICE, EXPERT_TELEOP, NOVICE_TELEOP, NEVER)}
CORRECTING = tuple(name for name, c in CORRECTORS.items() if c.takes_over)
"""The presets that correct (every one but ``never``)."""


def get_corrector(name: str) -> CorrectorHabits:
    try:
        return CORRECTORS[name]
    except KeyError:
        raise SimOperatorError(f"unknown corrector {name!r}; known: "
                               f"{', '.join(CORRECTORS)}") from None


def handed_over(changes: list[ControlChange]) -> ControlChange | None:
    """The change that gave the operator the robot, if control is theirs now (the latest
    change left one of the task policy's states for a correction state, or stayed in one)."""
    for change in reversed(changes):
        if change.state not in CORRECTION_STATES:
            return None
        if change.previous_state in AUTONOMOUS_STATES:
            return change
    return None


class Judgement:
    """A person's running impression of the policy: is it heading away, or stuck?"""

    def __init__(self, habits: CorrectorHabits, rest_z: float, started: float) -> None:
        self.habits = habits
        self.rest_z = rest_z
        self.started = started
        self._seen: deque[tuple[float, bool, float]] = deque()  # (time, held, distance)
        self._carry: tuple[float, float] | None = None  # (since, nearest) of the held carry

    def restart(self, rest_z: float, now: float) -> None:
        """The policy (re)starts from here: judge it afresh."""
        self.rest_z, self.started = rest_z, now
        self._seen.clear()
        self._carry = None

    def update(self, now: float, ee: np.ndarray, obj: np.ndarray, goal: np.ndarray,
               held: bool) -> str | None:
        """Why to take over now (``away``, ``no_grasp``, ``stalled``), or None."""
        h = self.habits
        if not held and float(np.linalg.norm((obj - goal)[:2])) < IN_BOX_M:
            # Placed: the hand lifting clear while the object settles is the task finishing.
            self._seen.clear()
            self._carry = None
            return None
        if held:
            distance = float(np.linalg.norm((obj - goal)[:2]))
        else:
            distance = float(np.linalg.norm(obj - ee))
        self._seen.append((now, held, distance))
        while self._seen and self._seen[0][0] < now - h.away_window_s:
            self._seen.popleft()
        same = [d for t, was_held, d in self._seen if was_held == held]
        if len(same) >= 2 and now - self._seen[0][0] >= 0.8 * h.away_window_s \
                and distance - min(same) > h.away_m:
            log.info("heading away: %s %.3f m, %.3f m at nearest in the last %.1f s",
                     "object to box" if held else "hand to object", distance, min(same),
                     h.away_window_s)
            return "away"
        if self._stalled(now, held, distance):
            return "stalled"
        lifted = obj[2] - self.rest_z > HELD_LIFT_M
        if not lifted and now - self.started > h.grasp_patience_s:
            return "no_grasp"
        if lifted:
            self.started = now  # patience is for a grasp that is not happening
        return None

    def _stalled(self, now: float, held: bool, distance: float) -> bool:
        """A held carry, not yet over the box, that has not come `carry_gain_m` nearer it in
        `carry_patience_s`."""
        if not held:
            self._carry = None
            return False
        if self._carry is None or distance < self._carry[1] - self.habits.carry_gain_m:
            self._carry = (now, distance)
            return False
        return distance > OVER_BOX_M and now - self._carry[0] > self.habits.carry_patience_s


def _held(runtime: OperatorRuntime, target: str, rest_z: float) -> bool:
    view = runtime.seen()
    obj = view.object(target).position
    return bool(obj[2] - rest_z > HELD_LIFT_M
                and np.linalg.norm(obj - view.ee.position) < HELD_NEAR_M)


async def watch_autonomy(runtime: OperatorRuntime, layout: TaskLayout, strategy: GraspStrategy,
                         report: PlanReport, controls: ControlLog,
                         habits: CorrectorHabits = EXPERT) -> PlanReport:
    """Watch the policy for the whole episode and correct it when handed the robot or when it
    goes wrong (`CorrectorHabits`); never returns: the episode's end cancels it."""
    view = runtime.seen()
    target = layout.target_name(list(view.state.objects))
    rest_z = float(view.object(target).position[2])
    judgement = Judgement(habits, rest_z, runtime.clock())
    hand_backs = 0
    while True:
        await runtime.tick()
        if not habits.takes_over:
            continue
        change = handed_over(controls.changes)
        if change is not None:
            # A detector's hand-over (or our own press): seen a reaction delay after it came.
            if runtime.clock() - change.received_at < runtime.skill.reaction_delay_s:
                continue
        elif _policy_grasping(controls):
            # The grasp policy grasps for the task policy: it moves as no task policy would
            # (it backs off to approach); a person judges the carry and what follows afresh.
            judgement.restart(rest_z, runtime.clock())
            continue
        elif habits.judge and _policy_drives(controls):
            view = runtime.seen()
            if view.state.control.source != ControlSource.POLICY_TASK:
                continue
            ee, obj = view.ee.position, view.object(target).position
            goal = view.object(layout.goal).position
            reason = judgement.update(runtime.clock(), ee, obj, goal,
                                      _held(runtime, target, rest_z))
            if reason is None:
                continue
            report.own_takeovers.append(reason)
            log.info("corrector takes over: %s", reason)
            await runtime.client.send_intent(IntentKind.TAKE_OVER, source="button")
            if not await _wait_for(runtime, lambda: handed_over(controls.changes) is not None,
                                   HAND_OVER_WAIT_S):
                continue
        else:
            continue
        finish = hand_backs >= habits.hand_backs
        if await correct(runtime, layout, strategy, report, target, rest_z, finish=finish,
                         controls=controls if habits.grasp_assist else None):
            hand_backs += 1
            report.corrector_hand_backs += 1
            await runtime.client.send_intent(IntentKind.HAND_BACK, source="button")
            await _wait_for(runtime, lambda: _policy_drives(controls), 5.0)
            judgement.restart(rest_z, runtime.clock())


def _policy_drives(controls: ControlLog) -> bool:
    """The task policy drives the arm: alone, or carrying what the grasp policy grasped."""
    return controls.state in (ControlState.POLICY_TASK, ControlState.POLICY_TASK_GRASP_HELD)


def _policy_grasping(controls: ControlLog) -> bool:
    """The grasp policy grasps for the task policy (its own hand-over)."""
    return controls.state == ControlState.POLICY_TASK_GRASP


async def _wait_for(runtime: OperatorRuntime, done: Callable[[], bool], timeout_s: float) -> bool:
    deadline = runtime.clock() + timeout_s
    while not done():
        if runtime.clock() > deadline:
            return False
        await runtime.tick()
    return True


async def correct(runtime: OperatorRuntime, layout: TaskLayout, strategy: GraspStrategy,
                  report: PlanReport, target: str, rest_z: float, *, finish: bool,
                  controls: ControlLog | None = None,
                  assist: AssistHabits = ASSIST) -> bool:
    """One correction; True when it ends by handing back (the object is up and `finish` is
    off), False when the person finished the task (the episode ends). With `controls` its grasp
    is handed to the grasp policy (until `assist.policy_requests` failures this episode), else
    teleoperated."""
    report.corrections += 1
    held = _held(runtime, target, rest_z)
    # Match the robot's hand before engaging, or the clutch would open it with ours.
    await runtime.set_hand(*hand_posture(runtime, strategy, "closed" if held else "open"),
                           duration_s=0.2)
    await runtime.engage()
    while True:
        if not held:
            position, rotation = runtime.goal
            await runtime.move_to(position + np.array([0.0, 0.0, CLEAR_M]), rotation,
                                  settle=False)
            if controls is not None and len(report.policy_failures) < assist.policy_requests:
                held = await grasp_by_request(runtime, controls, strategy, report, target,
                                              assist)
            else:
                held = await teleop_grasp(runtime, target, strategy, report)
            if not held:
                continue  # out of attempts: look again (the episode's end stops this)
            if not finish:
                await runtime.release()  # the hand stays closed: the policy carries it on
                return True
        await place(runtime, layout, target, strategy, report)
        await runtime.wait(1.0)  # the server's verdict; without one, the object missed
        held = _held(runtime, target, rest_z)
