"""How a person uses the assisted modes: drive near the object, let the grasp policy grasp.

The motor model (Fitts-timed reaches, tremor, reaction delay, aim error, mistakes) is the one
teleoperation uses; what changes is the *plan*, as it would for a person who has been told what
the mode does:

- ``assist-manual``: a gross approach to the hover point over the pre-grasp, aiming only to be
  *near* it (``approach_tolerance_m``, so Fitts' law makes it a fast, coarse reach and the
  closed-loop settling ends early) — then, on seeing the hand arrive (a reaction delay after
  it did: the operator's view is that old), press "grasp" (``request_grasp``). A person who
  has watched the policy once presses there, over the object (``press_at="hover"``): the
  policy's transit passes a point 10 cm over its own pre-grasp, so a descent beside the object
  first is undone by the policy rising again.
  ``press_at="pregrasp"`` keeps the teleop habit of descending first (the recordings of
  ``tandem collect switcher`` before this habit existed press there). ``press_at="object"`` is
  the person who has also seen that the policy turns the wrist to the grasp it picks: they bring
  the open hand over the object with the wrist as it is and press. The other two turn the wrist
  into the operator's own grasp first (with the side grasp the operator used until the top
  grip, ~170° from the xArm's rest pose, ~5 s at a person's wrist speed), which the policy
  then turned back 100-175°. While the policy drives the operator
  holds the hand still (a clutched device moving 5 cm would take control back by motion) and
  keeps streaming. With ``preshape_on_reach`` a tracked hand forms the grasp on the way in, as
  people reaching for an object do, and presses once it is formed.
- ``assist-neural``: approach the way the switcher's training recordings show people about to
  hand over, so that it recognises the moment: by default (``neural_hold_at="object"``) the
  ``press_at="object"`` approach of ``tandem collect switcher``'s operators, whose recordings
  the shipped switcher learnt from (open hand over the object, wrist as it is), then hold there
  for up to ``switch_wait_s`` for the switcher to take over. ``"pregrasp"`` approaches as in
  teleop instead, hand pre-shaped, the coarse hover then the precise descent to the pre-grasp
  (where switchers trained on simulated descents, ``tandem train switcher --data sim``, learnt
  to fire); ``"hover"`` holds at the hover point, where an ``assist-manual`` operator with
  ``press_at="hover"`` presses. If it does not take over, grasp by teleoperation from there.

When the policy gives the robot back holding the object (the hand holds, the arm follows the
operator), the operator closes their own hand too — gripping along, which is also the first
half of the release gesture (close, then open) — carries and places as in teleop, and opening
the hand releases the grasp. When the policy fails (``failure:<reason>``), a person tries the
tool once more with a fresh approach (the failure may have been the approach), and after a
second failure stops trusting it for this episode and grasps by teleoperation
(``policy_requests``). That is also what they do if the policy runs past their patience
(``take_over``) or never takes the robot after a request.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import Coroutine
from dataclasses import dataclass
from typing import Any

import numpy as np

from clients.session.tasks import cancel_and_wait
from clients.sim_operator.control import ControlLog, HandOver, HandOverStatus, hand_over_outcome
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import GraspStrategy, Posture
from clients.sim_operator.plans import (
    PlanReport,
    TaskLayout,
    aim_grasp,
    aim_object,
    backed_off,
    close_in,
    hand_posture,
    place,
    teleop_grasp,
)
from clients.sim_operator.runtime import OperatorRuntime
from protocol import IntentKind, Trigger

# What a hand-over that the server never explained, or never took, is filed under (in the
# trigger vocabulary, like the failures the server reports).
_UNKNOWN_FAILURE = str(Trigger.failure("unknown"))
_REQUEST_IGNORED = str(Trigger.failure("request_ignored"))

log = logging.getLogger(__name__)

ASSIST_MANUAL = "assist-manual"
ASSIST_NEURAL = "assist-neural"
ASSISTED_MODES = (ASSIST_MANUAL, ASSIST_NEURAL)
PRESS_POINTS = ("hover", "pregrasp", "object")
HOLD_POINTS = ("pregrasp", "hover", "object")


@dataclass(frozen=True)
class AssistHabits:
    """How a person uses the assist; every number is a behavioural choice, said why below."""

    approach_tolerance_m: float = 0.03
    """How near the pre-grasp a gross approach aims: about an object's width (3-5 cm). The grasp
    policy plans from wherever the palm is, so a person only needs to bring the hand *near*;
    Fitts' law with this target width is what makes the approach faster than the fine
    alignment of a teleoperated grasp."""
    request_answer_s: float = 1.5
    """After pressing "grasp", how long before concluding nothing happened (a missed press):
    several reaction times, longer than a server round trip by far."""
    policy_patience_s: float = 20.0
    """How long a person watches the policy before taking over by button (the server's own
    grasp timeout is 12 s, so this fires only if that does not)."""
    switch_wait_s: float = 2.0
    """``assist-neural``: how long a person holds the hand for the switcher (``neural_hold_at``) —
    a long deliberate pause (pauses between movements are 0.05-0.8 s) — before grasping alone."""
    neural_hold_at: str = "object"
    """``assist-neural``: where that hold is: with the open hand over the object, the wrist as
    it is (``object``, the default), where an ``assist-manual`` operator with
    ``press_at="object"`` presses, as in the recordings the shipped switcher learnt from; at the
    pre-grasp after the precise descent, as a teleoperated grasp would go (``pregrasp``); or at
    the hover point over it (``hover``), where one with ``press_at="hover"`` presses. The person
    holds the hand where they would have pressed, so a switcher trained on those presses sees
    the moment it learnt."""
    policy_requests: int = 2
    """Hand-overs a person tries per episode before grasping by teleoperation."""
    press_at: str = "hover"
    """``assist-manual``: where the gross approach ends and "grasp" is pressed: ``hover`` (over
    the pre-grasp, where the policy's transit passes anyway) or ``pregrasp`` (after the
    teleop-style descent beside the object)."""
    press_lead_s: float = 0.0
    """``assist-manual``: how long before one's own reach ends "grasp" is pressed; 0: on seeing
    the robot there. A practised operator chains the press onto the reach, as people start the
    next action of a sequence before the current movement has ended, so the robot is still
    coming in at the press. The hand goes on to the reach's end until the policy takes the
    robot. (Pressing on sight puts a still hand in the frames before every switch, which a
    single-frame switcher cannot tell apart: docs/benchmarks-history.md, Table III.)"""

    hover_clearance_m: float = 0.05
    """``press_at="object"``: how far the open hand's lowest point stays above the object's top
    while a person holds the hand over it: clear of it, with a margin for the aim error."""
    preshape_on_reach: bool = False
    """With a tracked hand and a power grasp (either assisted mode): form the grasp with one's own
    hand during the reach, as people reaching for an object do (the hand starts closing part-way
    through the transport, to an aperture matched to the object's size, and is formed about when
    it arrives), and press "grasp" (``assist-manual``) once the hand is formed and the robot is
    seen there; ``assist-neural`` operators approach the same way, so a switcher trained on
    such presses sees the hand it learnt from. Off, the hand stays open until the press (the
    habit of the earlier recordings). A controller's trigger has no shape to form, so
    controller operators are the same either way."""
    preshape_lead: float = 0.4
    """With ``preshape_on_reach``: the share of the reach's duration before the hand starts to
    close. In reach-to-grasp the aperture peaks at 60-70 % of the transport; the Ability hand's
    open posture is already wider than any object here, so closing starts a little earlier."""

    def __post_init__(self) -> None:
        if self.hover_clearance_m < 0:
            raise SimOperatorError("hover clearance must be >= 0")
        if self.press_lead_s < 0:
            raise SimOperatorError("press_lead_s must be >= 0 (seconds before the reach ends)")
        if not 0.0 <= self.preshape_lead < 1.0:
            raise SimOperatorError("preshape_lead is a share of the reach: in [0, 1)")
        if self.approach_tolerance_m <= 0 or self.policy_requests < 1:
            raise SimOperatorError("approach tolerance must be > 0 and policy_requests >= 1")
        if self.press_at not in PRESS_POINTS:
            raise SimOperatorError(
                f"press_at must be one of {', '.join(PRESS_POINTS)}, not {self.press_at!r}")
        if self.neural_hold_at not in HOLD_POINTS:
            raise SimOperatorError(f"neural_hold_at must be one of {', '.join(HOLD_POINTS)}, "
                                   f"not {self.neural_hold_at!r}")
        if min(self.request_answer_s, self.policy_patience_s, self.switch_wait_s) <= 0:
            raise SimOperatorError("assist waiting times must be > 0")


async def assisted_pick_and_place(
    runtime: OperatorRuntime, layout: TaskLayout, strategy: GraspStrategy, report: PlanReport,
    *, mode: str, controls: ControlLog, habits: AssistHabits = AssistHabits(),
) -> PlanReport:
    """Run the whole plan once in an assisted ``mode`` (grasp by hand-over, carry, place)."""
    if mode not in ASSISTED_MODES:
        raise SimOperatorError(f"{mode!r} is not an assisted mode ({', '.join(ASSISTED_MODES)})")
    target = layout.target_name(list(runtime.seen().state.objects))
    shapes_on_reach = _shapes_on_reach(runtime, strategy, habits)
    manual = mode == ASSIST_MANUAL
    for attempt in range(1, runtime.skill.max_grasp_attempts + 1):
        if len(report.policy_failures) >= habits.policy_requests:
            break  # the tool failed twice: grasp alone
        await runtime.hesitate()
        mark = controls.mark()
        aimed = None  # the operator's own grasp, aimed where the approach needs it
        if (habits.press_at if manual else habits.neural_hold_at) == "object":
            # Only a press has a lead: the assist-neural operator holds there.
            approach = _hover_over_object(runtime, strategy, habits, target, report,
                                          lead_s=habits.press_lead_s if manual else 0.0)
        else:
            aimed = aim_grasp(runtime, target, strategy, report)
            _, grasp_rotation, pregrasp, above = aimed
            approach = (
                _gross_approach(runtime, habits, above, pregrasp, grasp_rotation)
                if manual else
                _approach_for_switcher(runtime, strategy, habits, above, pregrasp, grasp_rotation,
                                       formed=shapes_on_reach))
        if shapes_on_reach:
            approach = _shaping_while_reaching(
                runtime, habits, reach_preshape(strategy, report.object_half_height, runtime.rng),
                approach)
        handed = await _unless_handed_over(runtime, controls, mark, approach)
        if not handed and manual:
            # The approach ended on *seeing* the hand arrive (or, with a press lead, that long
            # before the reach ends), and what the operator sees is already the reaction delay
            # old (`OperatorRuntime.view`): press now. (Waiting the delay again here counted it
            # twice; teleop acts on the same sight at once.)
            report.grasp_requests += 1
            await runtime.client.send_intent(IntentKind.REQUEST_GRASP, source="button")
        elif not handed:
            handed = await _unless_handed_over(runtime, controls, mark,
                                               runtime.wait(habits.switch_wait_s))
            if not handed:
                report.notes.append(f"attempt {attempt}: the switcher did not take over")
                report.self_grasps += 1
                if aimed is None:  # held over the object: aim one's own grasp only now
                    aimed = aim_grasp(runtime, target, strategy, report)
                grasp_position, grasp_rotation, _, _ = aimed
                grasped = await _teleop_or_policy(
                    runtime, controls, habits, report, strategy,
                    close_in(runtime, target, strategy, report, grasp_position, grasp_rotation,
                             attempt))
                if grasped:
                    await place(runtime, layout, target, strategy, report)
                    return report
                continue
        status = await _follow_policy(runtime, controls, mark, habits,
                                      requested=manual and not handed)
        if status.outcome == HandOver.HELD:
            await _carry_away(runtime, layout, target, strategy, report)
            return report
        await _after_policy_failure(runtime, strategy, report, status, attempt)
    report.self_grasps += 1
    grasped = await _teleop_or_policy(runtime, controls, habits, report, strategy,
                                      teleop_grasp(runtime, target, strategy, report))
    if grasped:
        await place(runtime, layout, target, strategy, report)
    return report


async def grasp_by_request(runtime: OperatorRuntime, controls: ControlLog,
                           strategy: GraspStrategy, report: PlanReport, target: str,
                           habits: AssistHabits = AssistHabits()) -> bool:
    """One ``assist-manual``-style hand-over on its own (an ``autonomy`` correction's grasp):
    the gross approach, the press, watching the policy. True when it holds the object (the
    operator then grips along and drives the arm again); after a failure the operator drives
    again with the hand open, backed off the object."""
    await runtime.hesitate()
    mark = controls.mark()
    if habits.press_at == "object":
        await _hover_over_object(runtime, strategy, habits, target, report,
                                 lead_s=habits.press_lead_s)
    else:
        _, rotation, pregrasp, above = aim_grasp(runtime, target, strategy, report)
        await _gross_approach(runtime, habits, above, pregrasp, rotation)
    report.grasp_requests += 1
    await runtime.client.send_intent(IntentKind.REQUEST_GRASP, source="button")
    status = await _follow_policy(runtime, controls, mark, habits, requested=True)
    if status.outcome == HandOver.HELD:
        await _take_the_held_object(runtime, strategy, report)
        return True
    await _after_policy_failure(runtime, strategy, report, status, report.grasp_requests)
    return False


def _hover_over_object(runtime: OperatorRuntime, strategy: GraspStrategy,
                       habits: AssistHabits, target: str, report: PlanReport,
                       *, lead_s: float) -> Coroutine[Any, Any, Any]:
    """The gross approach of a person who leaves the grasp to the policy: bring the open hand
    over the object (aiming as imprecisely as for any grasp), the wrist left as it is: the
    policy turns it to the grasp it picks, so turning it first is wasted time. Ends `lead_s`
    before the reach does (`_until_the_reach_nearly_ends`)."""
    aimed = aim_object(runtime, target, report)
    rotation = runtime.goal[1]
    hover = strategy.hover_over(aimed, rotation, habits.hover_clearance_m)
    return _until_the_reach_nearly_ends(
        runtime, lead_s, runtime.move_to(hover, rotation, tolerance=habits.approach_tolerance_m))


async def _until_the_reach_nearly_ends(runtime: OperatorRuntime, lead_s: float,
                                       move: Coroutine[Any, Any, Any]) -> None:
    """Make `move` (one `OperatorRuntime.move_to`) until its reach has `lead_s` left, then
    return (the press comes next); with no lead, the whole move. The hand keeps to the reach,
    which stays the runtime's, until the policy takes the robot
    (`OperatorRuntime.yield_to_policy`) or the next movement replaces it; only the watching
    for the robot to arrive is dropped."""
    if lead_s <= 0:
        await move
        return
    task = asyncio.ensure_future(move)
    try:
        await runtime.tick()  # the reach has started
        while not task.done() and runtime.reach_remaining_s > lead_s:
            await runtime.tick()
        if task.done():
            task.result()
    finally:
        await cancel_and_wait(task)


REACH_PRESHAPE_CLOSURE = (0.25, 0.5)
"""Finger closure of the hand formed on the way to a power grasp, from the largest objects
(half-height >= 6 cm) to the smallest (<= 2 cm): curled part-way, wider for a larger object."""
REACH_PRESHAPE_SCATTER = 0.03
"""Trial-to-trial scatter of that closure (a person's aperture varies by a few per cent)."""


def reach_preshape(strategy: GraspStrategy, half_height: float | None,
                   rng: np.random.Generator) -> Posture:
    """The hand a person forms while reaching for an object of (seen) `half_height`: fingers
    curled part-way, the less the larger the object, thumb as in the strategy's pre-shape."""
    small, large = 0.02, 0.06
    size = float(np.clip(((half_height or 0.03) - small) / (large - small), 0.0, 1.0))
    wide, tight = REACH_PRESHAPE_CLOSURE
    closure = tight + (wide - tight) * size + rng.normal(0.0, REACH_PRESHAPE_SCATTER)
    return float(np.clip(closure, 0.0, 1.0)), strategy.hand_preshape[1]


def _shapes_on_reach(runtime: OperatorRuntime, strategy: GraspStrategy,
                     habits: AssistHabits) -> bool:
    return (habits.preshape_on_reach and runtime.device.tracks_fingers
            and strategy.hand_style == "power")


async def _shaping_while_reaching(runtime: OperatorRuntime, habits: AssistHabits,
                                  posture: Posture, approach: Coroutine[Any, Any, Any]) -> None:
    """Make the `approach` while the hand forms `posture`: it starts closing after
    ``preshape_lead`` of the first reach and takes the rest of it (a person's timing varies,
    0.8-1.3x); returns once the approach is done *and* the hand is formed."""
    task = asyncio.ensure_future(approach)
    try:
        await runtime.tick()  # the reach has started: its duration is known
        reach_s = runtime.reach_remaining_s
        lead = habits.preshape_lead * reach_s
        started = runtime.clock()
        while not task.done() and runtime.clock() - started < lead:
            await runtime.tick()
        shape_s = max(0.3, (reach_s - lead) * float(runtime.rng.uniform(0.8, 1.3)))
        closure, thumb = posture
        travel = max(abs(closure - runtime.closure), 0.05)
        await runtime.set_hand(closure, thumb, duration_s=shape_s / travel, wait=False)
        formed_at = runtime.clock() + shape_s
        await task
        if runtime.clock() < formed_at:
            await runtime.wait(formed_at - runtime.clock())
    finally:
        await cancel_and_wait(task)


async def _gross_approach(runtime: OperatorRuntime, habits: AssistHabits, above: np.ndarray,
                          pregrasp: np.ndarray, rotation: np.ndarray) -> None:
    """To the hover point, and on down to the pre-grasp if the press is there; the press lead
    counts from the end of the last reach."""
    tolerance = habits.approach_tolerance_m
    last = above
    if habits.press_at == "pregrasp":
        await runtime.move_to(above, rotation, tolerance=tolerance)
        last = pregrasp
    await _until_the_reach_nearly_ends(runtime, habits.press_lead_s,
                                       runtime.move_to(last, rotation, tolerance=tolerance))


async def _approach_for_switcher(runtime: OperatorRuntime, strategy: GraspStrategy,
                                 habits: AssistHabits, above: np.ndarray, pregrasp: np.ndarray,
                                 rotation: np.ndarray, *, formed: bool) -> None:
    """``formed``: the hand is being formed during the reach (``preshape_on_reach``), so it
    is not re-shaped over the object. Ends where the operator holds for the switcher
    (``habits.neural_hold_at``)."""
    await runtime.move_to(above, rotation, tolerance=habits.approach_tolerance_m)
    if not formed:
        await runtime.set_hand(*hand_posture(runtime, strategy, "preshape"))
    if habits.neural_hold_at == "pregrasp":
        await runtime.move_to(pregrasp, rotation)  # slows down near the object: a precise reach


async def _unless_handed_over(runtime: OperatorRuntime, controls: ControlLog, mark: int,
                              work: Coroutine[Any, Any, Any]) -> bool:
    """Do ``work`` (the operator driving) until it ends or a policy takes the robot; True if a
    policy took it (the operator then stops driving and holds still)."""
    task = asyncio.ensure_future(work)
    try:
        while not task.done():
            if hand_over_outcome(controls.since(mark)).outcome != HandOver.NONE:
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
                runtime.yield_to_policy()
                return True
            await runtime.tick()
        task.result()
    finally:
        await cancel_and_wait(task)
    if hand_over_outcome(controls.since(mark)).outcome != HandOver.NONE:
        runtime.yield_to_policy()
        return True
    return False


async def _teleop_or_policy(runtime: OperatorRuntime, controls: ControlLog,
                            habits: AssistHabits, report: PlanReport, strategy: GraspStrategy,
                            work: Coroutine[Any, Any, bool]) -> bool:
    """A teleoperated grasp; in ``assist-neural`` the switcher may still take over during it,
    and then the operator lets the policy finish. True if the object is in the hand."""
    mark = controls.mark()
    grasped: list[bool] = []

    async def run() -> None:
        grasped.append(await work)

    if not await _unless_handed_over(runtime, controls, mark, run()):
        return bool(grasped and grasped[0])
    status = await _follow_policy(runtime, controls, mark, habits, requested=False)
    if status.outcome == HandOver.HELD:
        await _take_the_held_object(runtime, strategy, report)
        return True
    report.policy_failures.append(status.trigger or _UNKNOWN_FAILURE)
    await runtime.resume_driving()
    return False


async def _follow_policy(runtime: OperatorRuntime, controls: ControlLog, mark: int,
                         habits: AssistHabits, *, requested: bool) -> HandOverStatus:
    """Watch the policy (hands still) until it gives the robot back; the status says how."""
    started = runtime.clock()
    seen_running = False
    took_over = False
    while True:
        status = hand_over_outcome(controls.since(mark))
        if status.outcome != HandOver.NONE and not seen_running:
            seen_running = True
            runtime.yield_to_policy()  # (again, if it was the switcher: it is idempotent)
        if status.outcome in (HandOver.HELD, HandOver.FAILED, HandOver.TAKEN_OVER):
            await runtime.wait(runtime.skill.reaction_delay_s)  # sees the robot is theirs again
            return status
        waited = runtime.clock() - started
        if status.outcome == HandOver.NONE and requested and waited > habits.request_answer_s:
            return status  # the press did nothing (e.g. the server held the robot just then)
        if (status.outcome == HandOver.RUNNING and waited > habits.policy_patience_s
                and not took_over):
            took_over = True
            await runtime.client.send_intent(IntentKind.TAKE_OVER, source="button")
        await runtime.tick()


GRIP_ALONG_TRACKED = (0.6, 0.85)
"""A tracked hand gripping along with a power grasp: half closed, as round the held object.
The server reads a tracked hand's closure as its thumb-index pinch; a full fist brings the
fingertips apart again (pinch ~0.35, within tracking noise of the 0.3 release level), whereas
a half-closed hand reads ~0.8, clearly above the 0.6 that arms the release."""

GRIP_ALONG_TRIGGER = 1.0
"""A controller gripping along: the trigger pressed fully, past the 0.6 that arms the release
(a grasp of one's own may hold it part-way, ``GraspStrategy.trigger_closed``)."""


async def grip_along(runtime: OperatorRuntime, strategy: GraspStrategy) -> None:
    """The policy holds the object: close one's own hand too (it does not move the held robot
    hand; closing then opening is the release gesture), and take the arm back. The hand closes
    while the arm sets off, as a person's would: nothing waits on the closing (the release
    gesture's opening comes only after the carry)."""
    if runtime.device.tracks_fingers and strategy.hand_style == "power":
        await runtime.set_hand(*GRIP_ALONG_TRACKED, wait=False)
    elif runtime.device.tracks_fingers:
        await runtime.set_hand(*hand_posture(runtime, strategy, "closed"), wait=False)
    else:
        await runtime.set_hand(GRIP_ALONG_TRIGGER, None, wait=False)
    await runtime.resume_driving()


async def _carry_away(runtime: OperatorRuntime, layout: TaskLayout, target: str,
                      strategy: GraspStrategy, report: PlanReport) -> None:
    await _take_the_held_object(runtime, strategy, report)
    await place(runtime, layout, target, strategy, report)


async def _take_the_held_object(runtime: OperatorRuntime, strategy: GraspStrategy,
                                report: PlanReport) -> None:
    report.policy_lifts += 1
    report.grasped = True
    await grip_along(runtime, strategy)


async def _after_policy_failure(runtime: OperatorRuntime, strategy: GraspStrategy,
                                report: PlanReport, status: HandOverStatus, attempt: int) -> None:
    if status.outcome == HandOver.NONE:
        report.notes.append(f"attempt {attempt}: the grasp request was not taken")
        report.policy_failures.append(_REQUEST_IGNORED)
        return
    report.policy_failures.append(status.trigger or _UNKNOWN_FAILURE)
    report.notes.append(f"attempt {attempt}: the policy gave the robot back ({status.trigger})")
    await runtime.resume_driving()
    await runtime.set_hand(*hand_posture(runtime, strategy, "open"))
    await runtime.move_to(backed_off(runtime, strategy, 0.03), settle=False)
