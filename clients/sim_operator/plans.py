"""Per-task plans: what a person does to solve each task, step by step, watching the scene.

Every Tandem task is "pick the object, put it somewhere": into the box (``pick_place``), onto the
cube (``stack``), into the container (``insertion``). A plan reaches above the object (aiming
imprecisely, sometimes badly: a skill's mistake rate), descends, closes the hand, lifts, and
*looks*: if the object did not come up, it opens the hand and tries again with a fresh look.
Then it carries the object over the goal, lowers it, opens the hand and retreats. Placement
uses where the object is *seen* in the hand, as a person corrects for a grasp that is off-centre.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.grasp import GraspStrategy, Posture, object_half_height
from clients.sim_operator.perception import SeenPose
from clients.sim_operator.runtime import OperatorRuntime
from protocol.rotations import axis_angle_to_matrix

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TaskLayout:
    """What a person is told about a task: which object goes where, and how high the goal is."""

    task: str
    goal: str
    """Name of the goal fixture in ``State.objects``; the target is the other object."""
    goal_surface: str
    """``floor``: the goal's origin is its floor (box, container); ``top``: the goal is an object
    resting on the table whose top is twice its centre height (the cube)."""
    rim_height: float
    """Height above the goal's origin the carried object must clear (box and cup walls)."""
    release_gap: float
    """Height above the goal surface at which the object's bottom is released."""
    place_precision: float
    """Settle tolerance for the final placement (the container leaves ~1 cm of clearance)."""
    upright: bool = False
    """Whether the object must end standing (its own +z up): a person then turns the hand to
    stand a tilted object up before setting it down."""

    def target_name(self, object_names: list[str]) -> str:
        others = [name for name in object_names if name != self.goal]
        if self.goal not in object_names or len(others) != 1:
            raise SimOperatorError(
                f"{self.task}: expected the goal {self.goal!r} and one object, got {object_names}"
            )
        return others[0]

    def surface_z(self, goal_position: np.ndarray) -> float:
        if self.goal_surface == "top":
            return 2.0 * float(goal_position[2])
        return float(goal_position[2])


LAYOUTS: dict[str, TaskLayout] = {
    "pick_place": TaskLayout("pick_place", "box", "floor", rim_height=0.05, release_gap=0.02,
                             place_precision=0.02),
    "stack": TaskLayout("stack", "cube", "top", rim_height=0.0, release_gap=0.008,
                        place_precision=0.008, upright=True),
    "insertion": TaskLayout("insertion", "container", "floor", rim_height=0.05,
                            release_gap=0.01, place_precision=0.006, upright=True),
}


def get_layout(task: str) -> TaskLayout:
    try:
        return LAYOUTS[task]
    except KeyError:
        raise SimOperatorError(f"the simulated operator knows no task {task!r}; "
                               f"known: {', '.join(LAYOUTS)}") from None


@dataclass
class PlanReport:
    grasped: bool = False
    placed: bool = False
    grasp_attempts: int = 0
    """All grasp attempts in the episode (every plan run)."""
    gross_misses: int = 0
    """Grasp attempts the skill's mistake rate spoiled on purpose."""
    failed_grasps: int = 0
    """Attempts after which the operator saw the object had not come up."""
    object_half_height: float | None = None
    notes: list[str] = field(default_factory=list)
    # Assisted modes (see clients.sim_operator.assisted).
    grasp_requests: int = 0
    """``request_grasp`` intents sent."""
    policy_grasps: int = 0
    """Hand-overs in which the grasp policy took the robot (requested or by the switcher), as
    the server's ``control`` events announced them (set at the episode's end)."""
    switcher_handovers: int = 0
    """Of those, the ones the switcher started."""
    policy_lifts: int = 0
    """Hand-overs that came back with the object held."""
    policy_failures: list[str] = field(default_factory=list)
    """Triggers of hand-overs that came back without the object (``failure:not_lifted``)."""
    self_grasps: int = 0
    """Times the operator gave up on the policy and grasped by teleoperation."""
    # Copilot (see clients.sim_operator.copilot).
    hand_grasps: int = 0
    """Times the operator saw the hand policy close on a reach."""
    hand_backs: int = 0
    """``hand_back`` intents sent because the release gesture did not open the hand."""
    # Autonomy (see clients.sim_operator.corrector).
    own_takeovers: list[str] = field(default_factory=list)
    """Why the corrector pressed "take over" itself (``away``, ``no_grasp``), in order."""
    corrections: int = 0
    """Corrections made (each hand-over the corrector took, by a detector or its own press)."""
    corrector_hand_backs: int = 0
    """Corrections that ended by handing the robot back to the task policy."""


CARRY_CLEARANCE = 0.04  # m the object's bottom clears the rim (or the goal top) while carrying
RETREAT_HEIGHT = 0.08
HOLD_CHECK_FRACTION = 0.5  # the object must rise by this share of the lift to count as held


def _aim_error(runtime: OperatorRuntime, gross: bool) -> np.ndarray:
    skill = runtime.skill
    error = np.zeros(3)
    error[:2] = runtime.rng.normal(0.0, skill.aim_error_m, size=2)
    if gross:
        angle = runtime.rng.uniform(0.0, 2.0 * np.pi)
        error[:2] += skill.gross_miss_m * np.array([np.cos(angle), np.sin(angle)])
    return error


def hand_posture(runtime: OperatorRuntime, strategy: GraspStrategy, which: str) -> Posture:
    """The hand posture for a phase, as this operator's device can express it."""
    if runtime.device.tracks_fingers:
        return {"preshape": strategy.hand_preshape, "closed": strategy.hand_closed,
                "open": strategy.hand_open}[which]
    trigger = {"preshape": strategy.trigger_preshape, "closed": strategy.trigger_closed,
               "open": 0.0}[which]
    return trigger, None


def backed_off(runtime: OperatorRuntime, strategy: GraspStrategy, rise: float) -> np.ndarray:
    """Away from the object: back out the way the hand came in, and up."""
    position, rotation = runtime.goal
    back = 0.5 * strategy.backoff * (rotation @ strategy.approach_axis)
    return position - back + np.array([0.0, 0.0, rise])


async def pick_and_place(runtime: OperatorRuntime, layout: TaskLayout,
                         strategy: GraspStrategy, report: PlanReport) -> PlanReport:
    """Run the whole plan once (grasp with retries, carry, place, retreat)."""
    target = layout.target_name(list(runtime.seen().state.objects))
    if not await teleop_grasp(runtime, target, strategy, report):
        return report
    await place(runtime, layout, target, strategy, report)
    return report


async def teleop_grasp(runtime: OperatorRuntime, target: str, strategy: GraspStrategy,
                       report: PlanReport) -> bool:
    """Grasp the object by teleoperation alone, with the skill's retries; True if it is up."""
    skill = runtime.skill
    for attempt in range(1, skill.max_grasp_attempts + 1):
        await runtime.hesitate()
        grasp_position, grasp_rotation, pregrasp, above = aim_grasp(runtime, target, strategy,
                                                                    report)
        await runtime.move_to(above, grasp_rotation)
        await runtime.set_hand(*hand_posture(runtime, strategy, "preshape"))
        if strategy.backoff > 0:
            await runtime.move_to(pregrasp, grasp_rotation)  # down beside the object...
        if await close_in(runtime, target, strategy, report, grasp_position, grasp_rotation,
                          attempt):
            return True
    return False


def aim_object(runtime: OperatorRuntime, target: str, report: PlanReport) -> np.ndarray:
    """Look at the object and aim at its centre, as imprecisely as the skill aims (sometimes a
    gross miss). Counts one grasp attempt."""
    skill = runtime.skill
    report.grasp_attempts += 1
    seen = runtime.seen().object(target)
    if report.object_half_height is None:
        # Judged while it stands on the table; in the hand its height is hard to read.
        report.object_half_height = object_half_height(seen.position)
    gross = bool(runtime.rng.random() < skill.mistake_rate)
    report.gross_misses += int(gross)
    return seen.position + _aim_error(runtime, gross)


def aim_grasp(runtime: OperatorRuntime, target: str, strategy: GraspStrategy,
              report: PlanReport) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Look at the object and decide where to grasp it: (grasp position, grasp rotation,
    pre-grasp position, hover position above the pre-grasp). Counts one grasp attempt."""
    aimed = aim_object(runtime, target, report)
    seen = runtime.seen().object(target)
    grasp_position, grasp_rotation = strategy.grasp_pose(aimed, seen.rotation)
    pregrasp = strategy.pregrasp(grasp_position, grasp_rotation)
    above = pregrasp + np.array([0.0, 0.0, strategy.approach_height])
    return grasp_position, grasp_rotation, pregrasp, above


async def close_in(runtime: OperatorRuntime, target: str, strategy: GraspStrategy,
                   report: PlanReport, grasp_position: np.ndarray, grasp_rotation: np.ndarray,
                   attempt: int) -> bool:
    """The fine part of a teleoperated grasp, from the pre-grasp: into the grasp, close, lift,
    look. True if the object came up; otherwise the hand is opened and backed off."""
    await runtime.move_to(grasp_position, grasp_rotation)  # ...then into the grasp
    await runtime.set_hand(*hand_posture(runtime, strategy, "closed"))
    await runtime.wait(0.2)  # feel the grip settle before pulling
    return await lift_and_look(runtime, target, strategy, report, grasp_position, attempt)


async def lift_and_look(runtime: OperatorRuntime, target: str, strategy: GraspStrategy,
                        report: PlanReport, grasp_position: np.ndarray, attempt: int) -> bool:
    """With the hand closed on the object: lift, and look whether it came up. True if it did;
    otherwise open the hand (after a grip of one's own, also the copilot's release gesture)
    and back off."""
    start_z = float(runtime.seen().object(target).position[2])
    await runtime.move_to(grasp_position + np.array([0.0, 0.0, strategy.lift_height]))
    await runtime.wait(runtime.skill.reaction_delay_s)
    risen = float(runtime.seen().object(target).position[2]) - start_z
    if risen > HOLD_CHECK_FRACTION * strategy.lift_height:
        report.grasped = True
        return True
    report.failed_grasps += 1
    report.notes.append(f"attempt {attempt}: object rose {risen * 100:.1f} cm")
    await runtime.set_hand(*hand_posture(runtime, strategy, "open"))
    await runtime.move_to(backed_off(runtime, strategy, 0.03), settle=False)
    return False


MAX_LEVELLING_RAD = np.radians(60.0)
"""A tilt a person stands up by turning the wrist; beyond it (an object lying in the hand) they
would regrasp, and the plan sets it down as it is."""


def levelling_turn(object_rotation: np.ndarray) -> np.ndarray:
    """The smallest rotation (3x3, base frame, whose +z is up) that turns the object's own +z
    axis vertical; identity when it is already, or tilted more than `MAX_LEVELLING_RAD`."""
    up = np.asarray(object_rotation, dtype=np.float64)[:, 2]
    axis = np.cross(up, (0.0, 0.0, 1.0))
    angle = float(np.arctan2(np.linalg.norm(axis), up[2]))
    if angle > MAX_LEVELLING_RAD:
        return np.eye(3)
    return axis_angle_to_matrix(axis, angle)  # a zero axis (upright or upside down): identity


def _stood_up(layout: TaskLayout, held: SeenPose, rotation: np.ndarray,
              in_hand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The hand's rotation and the object's offset from it once the hand has turned, about
    itself, to stand the held object up, where the task wants it standing."""
    if not layout.upright:
        return rotation, in_hand
    turn = levelling_turn(held.rotation)
    return turn @ rotation, turn @ in_hand


async def place(runtime: OperatorRuntime, layout: TaskLayout, target: str,
                strategy: GraspStrategy, report: PlanReport) -> None:
    """Carry the held object over the goal, lower it, open the hand, back away."""
    await carry_and_lower(runtime, layout, target, report)
    await runtime.set_hand(*hand_posture(runtime, strategy, "open"))
    await runtime.wait(0.3)
    await retreat(runtime, strategy, report)


async def retreat(runtime: OperatorRuntime, strategy: GraspStrategy, report: PlanReport) -> None:
    """Back away from the placed object, the way the hand came in, and up."""
    await runtime.move_to(backed_off(runtime, strategy, RETREAT_HEIGHT), settle=False)
    report.placed = True


async def carry_and_lower(runtime: OperatorRuntime, layout: TaskLayout, target: str,
                          report: PlanReport) -> None:
    """Carry the held object over the goal and lower it to where it is let go."""
    skill = runtime.skill
    view = runtime.seen()
    obj, ee = view.object(target), view.ee
    half = report.object_half_height or 0.03
    in_hand = obj.position - ee.position  # where the object hangs below the palm, as seen
    goal = view.object(layout.goal)
    surface = layout.surface_z(goal.position)
    aim = goal.position.copy()
    aim[:2] += runtime.rng.normal(0.0, skill.aim_error_m * 0.5, size=2)
    release_centre = np.array([aim[0], aim[1], surface + layout.release_gap + half])
    carry_centre = release_centre + np.array(
        [0.0, 0.0, max(layout.rim_height, 0.0) + CARRY_CLEARANCE])
    # A held object tilts in the hand (a tall prism gripped from the side hangs 15-35 degrees
    # off vertical) and, let go like that on the cube, topples off it. A person turns the hand
    # to stand it up first, about the hand, so the object's centre swings with it.
    rotation, in_hand = _stood_up(layout, obj, runtime.goal[1], in_hand)
    await runtime.move_to(carry_centre - in_hand, rotation)
    # Look again before lowering: the carried object may have swung (or tilted) in the hand.
    view = runtime.seen()
    held = view.object(target)
    rotation, in_hand = _stood_up(layout, held, rotation, held.position - view.ee.position)
    await runtime.move_to(release_centre - in_hand, rotation, tolerance=layout.place_precision)

