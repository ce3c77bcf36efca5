"""How a person uses ``copilot``: drive the arm as in teleop, let the hand policy grasp.

In ``copilot`` the operator's wrist or controller drives the arm exactly as in ``teleop``; the
hand is a hand policy's, which closes by itself once the open hand reaches the object (its
grasp site within 2.5 cm) and holds; the operator's fingers or trigger move nothing but the
release (close, then open; or ``hand_back``). A person told this keeps the teleop reach (the
same aim, the same pre-grasp above and descent beside the object: `plans.aim_grasp`, same skill
parameters) but does not shape or close their own hand on the way in, and instead of closing
it at the grasp watches the hand close (``state.hand.phase``, on the page: "Hand: policy —
holding"). Then:

- **held** (``holding``): grip along — the tracked hand half closed, the trigger pressed
  fully, as in the assisted modes (`assisted.grip_along`), which is the first half of the
  release — lift and look as in teleop (`plans.lift_and_look`), carry and lower as in teleop
  (`plans.carry_and_lower`), then **release**: a VR operator opens the hand and a controller
  operator lets go of the trigger (the second half: a close-then-open gesture, a trigger
  click), which is what each already does to let go in teleop. They watch the hand open
  (``open``) before retreating; if it still holds after `release_answer_s` (the gesture was not
  read) they press ``hand_back``, the explicit button, as a person presses what the screen
  says when a gesture did not take.
- **not closed** at the grasp (the aim missed the object by more than the trigger's reach):
  there is nothing to release; back off and look again, as after a teleop grasp that missed.
- **not lifted**: open the hand (the release gesture), back off, look again.

Nothing here is tuned to copilot except the waiting times (`CopilotHabits`), which are a
person's reaction-scale waits, chosen from the mode's timing, not from results.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

from clients.sim_operator.assisted import grip_along
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import GraspStrategy
from clients.sim_operator.plans import (
    PlanReport,
    TaskLayout,
    aim_grasp,
    backed_off,
    carry_and_lower,
    hand_posture,
    lift_and_look,
    retreat,
)
from clients.sim_operator.runtime import OperatorRuntime
from protocol import IntentKind
from protocol.vocabulary import HandPhase

log = logging.getLogger(__name__)

COPILOT = "copilot"
GRIPPING = (HandPhase.CLOSING, HandPhase.HOLDING)


@dataclass(frozen=True)
class CopilotHabits:
    """How long a person waits on the hand policy; each a behavioural choice, said why."""

    close_wait_s: float = 1.0
    """At the grasp, how long a person waits for the hand to start closing before concluding
    the hand is not at the object (several reaction times; the trigger fires on the step the
    grasp site comes near, so a hand that is there closes at once)."""
    hold_wait_s: float = 3.0
    """From the closing, how long before lifting anyway: the policy settles in well under its
    2 s closing limit; a person lifts when the fingers look still, or after that long."""
    release_answer_s: float = 1.5
    """After the release gesture, how long to wait for the hand to open before pressing
    ``hand_back`` (the policy opens over 0.5 s; a missed gesture shows as a hand that holds)."""

    def __post_init__(self) -> None:
        if min(self.close_wait_s, self.hold_wait_s, self.release_answer_s) <= 0:
            raise SimOperatorError("copilot waiting times must be > 0")


def seen_phase(runtime: OperatorRuntime) -> HandPhase | None:
    """The hand policy's phase as the operator sees it (late by the reaction delay); None when
    the server shows no hand policy."""
    hand = runtime.seen().state.hand
    return None if hand is None else HandPhase(hand.phase)


async def wait_for_phase(runtime: OperatorRuntime, phases: tuple[HandPhase, ...],
                         timeout_s: float) -> HandPhase | None:
    """Watch until the hand is seen in one of `phases`; that phase, or None after `timeout_s`."""
    deadline = runtime.clock() + timeout_s
    while True:
        phase = seen_phase(runtime)
        if phase in phases:
            return phase
        if runtime.clock() > deadline:
            return None
        await runtime.tick()


async def copilot_pick_and_place(runtime: OperatorRuntime, layout: TaskLayout,
                                 strategy: GraspStrategy, report: PlanReport,
                                 habits: CopilotHabits = CopilotHabits()) -> PlanReport:
    """Run the whole plan once (reach and let the hand grasp, with retries; carry; release)."""
    if seen_phase(runtime) is None:
        raise SimOperatorError("the server shows no hand policy (state.hand): not a copilot "
                               "session")
    target = layout.target_name(list(runtime.seen().state.objects))
    for attempt in range(1, runtime.skill.max_grasp_attempts + 1):
        if await _grasp_attempt(runtime, target, strategy, report, habits, attempt):
            await carry_and_lower(runtime, layout, target, report)
            await _release(runtime, strategy, report, habits)
            await retreat(runtime, strategy, report)
            return report
    return report


async def _grasp_attempt(runtime: OperatorRuntime, target: str, strategy: GraspStrategy,
                         report: PlanReport, habits: CopilotHabits, attempt: int) -> bool:
    """One reach as in teleop, the hand left to the policy; True if the object came up."""
    await runtime.hesitate()
    grasp_position, grasp_rotation, pregrasp, above = aim_grasp(runtime, target, strategy,
                                                                report)
    await runtime.move_to(above, grasp_rotation)
    if strategy.backoff > 0:
        await runtime.move_to(pregrasp, grasp_rotation)  # down beside the object...
    await runtime.move_to(grasp_position, grasp_rotation)  # ...then in: the hand closes itself
    if await wait_for_phase(runtime, GRIPPING, habits.close_wait_s) is None:
        report.failed_grasps += 1
        report.notes.append(f"attempt {attempt}: the hand did not close")
        await runtime.move_to(backed_off(runtime, strategy, 0.03), settle=False)
        return False
    report.hand_grasps += 1
    await wait_for_phase(runtime, (HandPhase.HOLDING,), habits.hold_wait_s)
    await grip_along(runtime, strategy)
    return await lift_and_look(runtime, target, strategy, report, grasp_position, attempt)


async def _release(runtime: OperatorRuntime, strategy: GraspStrategy, report: PlanReport,
                   habits: CopilotHabits) -> None:
    """Let go as this device lets go (open the hand / the trigger after gripping along); press
    ``hand_back`` if the hand is still seen gripping after `release_answer_s`."""
    await runtime.set_hand(*hand_posture(runtime, strategy, "open"))
    if await wait_for_phase(runtime, (HandPhase.OPEN,), habits.release_answer_s) is not None:
        return
    report.hand_backs += 1
    report.notes.append("the release gesture did not open the hand: hand_back")
    await runtime.client.send_intent(IntentKind.HAND_BACK, source="button")
    await wait_for_phase(runtime, (HandPhase.OPEN,), habits.release_answer_s)
