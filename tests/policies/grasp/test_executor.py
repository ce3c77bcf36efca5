"""End to end in the real simulator: approach, close and lift a can."""

import numpy as np
import pytest

from policies.geometry import pose7_to_matrix
from policies.grasp.executor import GraspExecutor
from policies.grasp.scene import reset_for_grasping
from policies.grasp.synthesis import GraspSampleSpace, sample_grasp

# The middle of the synthesis family: the side power grasp of sim.scripted.grasps.
SIDE_GRASP = GraspSampleSpace(
    azimuth=0.0, normal_tilt=(0.0, 0.0), fingers_left=1.0, finger_tilt=(0.4, 0.4), gap=(0.0, 0.0),
    past_thumb=(0.09, 0.09), across=(-0.01, -0.01), finger_flexion=(1.6, 1.6), finger_jitter=0.0,
    thumb_rotation=(-1.8, -1.8), thumb_flexion=(0.3, 0.3),
)


@pytest.fixture(scope="module")
def workcell():
    from sim.workcell import Workcell

    with Workcell("pick_place") as cell:
        yield cell


def _can_grasp(workcell, offset: tuple[float, float, float] = (0.0, 0.0, 0.0)):
    from sim.objects import get_object
    from sim.objects.meshes import object_mesh

    obs = reset_for_grasping(workcell, 0, "cylinder_00")
    pose = pose7_to_matrix(obs.objects["cylinder_00"])
    pose[:3, 3] += offset
    vertices = np.asarray(object_mesh(get_object("cylinder_00")).vertices) + pose[:3, 3]
    return obs, sample_grasp(np.random.default_rng(0), pose, vertices, SIDE_GRASP)


@pytest.mark.slow
def test_a_side_grasp_lifts_a_can_from_the_rest_pose(workcell) -> None:
    _, grasp = _can_grasp(workcell)
    outcome = GraspExecutor(workcell).execute(grasp)
    assert outcome.success, outcome
    assert outcome.object_rise > 0.05 and outcome.phase_steps["transit"] > 0


@pytest.mark.slow
def test_a_top_cage_grasp_lifts_a_ball_from_the_rest_pose(workcell) -> None:
    from policies.grasp.synthesis import TopGraspSampleSpace, sample_top_grasp
    from sim.objects import get_object
    from sim.objects.meshes import object_mesh

    obs = reset_for_grasping(workcell, 1, "sphere_00")
    pose = pose7_to_matrix(obs.objects["sphere_00"])
    vertices = np.asarray(object_mesh(get_object("sphere_00")).vertices) + pose[:3, 3]
    middle = TopGraspSampleSpace(
        heading_jitter=0.0, radial_share=1.0, pitch=(0.8, 0.8), across=(-0.007, -0.007),
        gap=(0.004, 0.004), along=(0.103, 0.103), finger_flexion=(1.0, 1.0), finger_jitter=0.0,
        thumb_rotation=(-1.8, -1.8), thumb_flexion=(0.4, 0.4),
    )
    grasp = sample_top_grasp(np.random.default_rng(0), pose, vertices, middle)
    executor = GraspExecutor(workcell)
    palm = pose7_to_matrix(obs.ee_pose)
    assert executor.arrived(obs, palm)
    palm[1, 3] += 0.01
    assert not executor.arrived(obs, palm)
    outcome = executor.execute(grasp)
    assert outcome.success, outcome


@pytest.mark.slow
def test_a_grasp_beside_the_object_lifts_nothing(workcell) -> None:
    _, grasp = _can_grasp(workcell, offset=(0.0, 0.15, 0.0))
    outcome = GraspExecutor(workcell).execute(grasp)
    assert not outcome.success and outcome.reason == "not_lifted"


@pytest.mark.slow
def test_plan_phases_come_in_order_and_skip_transit_from_the_pregrasp(workcell) -> None:
    obs, grasp = _can_grasp(workcell)
    executor = GraspExecutor(workcell)
    phases = [t.phase for t in executor.plan(grasp, pose7_to_matrix(obs.ee_pose), obs.hand_q)]
    order = ["transit", "approach", "close", "lift"]
    assert [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p] == order
    skipped = [t.phase for t in executor.plan(grasp, grasp.pregrasp(0.08), obs.hand_q, True)]
    assert skipped[0] == "approach" and len(skipped) < len(phases)


def test_the_transit_turns_the_palm_no_faster_than_its_turn_speed() -> None:
    # An operator's side-on palm and a palm-down grasp 150 degrees away: a leg timed by its
    # length alone turned the palm ~5 rad/s, far faster than the arm follows, and the lagging
    # arm swung the hand down through the object (Table II transit knocks).
    from itertools import pairwise

    from scipy.spatial.transform import Rotation

    from policies.geometry import rotation_angle
    from policies.grasp.executor import ExecutorConfig
    from policies.grasp.hand_pose import HandPose
    from sim.robots.specs import get_robot_spec

    spec = get_robot_spec("xarm7_ability")
    config = ExecutorConfig(transit_turn_speed=1.5)
    executor = GraspExecutor.for_planning(spec, config=config)
    start = executor.ik.forward(np.asarray(spec.rest_arm_q, dtype=np.float64))
    wrist = start.copy()
    wrist[:3, :3] = Rotation.from_rotvec([0.0, 0.0, np.radians(150)]).as_matrix() @ start[:3, :3]
    wrist[:3, 3] += (0.1, 0.05, -0.1)
    grasp = HandPose(wrist, np.full(len(spec.hand_joint_names), 0.8))
    targets = [t for t in executor.plan(grasp, start, np.asarray(spec.rest_hand_q))
               if t.phase == "transit"]
    palms = [start] + [t.palm for t in targets]
    per_tick = [rotation_angle(a[:3, :3], b[:3, :3]) for a, b in pairwise(palms)]
    # Each leg eases in and out (smoothstep): its fastest tick is 1.5x its mean.
    assert max(per_tick) <= 1.5 * config.transit_turn_speed * executor.dt * 1.001
    assert rotation_angle(targets[-1].palm[:3, :3], wrist[:3, :3]) < 1e-6


def test_a_hand_measured_a_hair_beyond_its_limits_is_never_commanded_there() -> None:
    from policies.grasp.hand_pose import HandPose
    from sim.robots.specs import get_robot_spec

    spec = get_robot_spec("xarm7_ability")
    executor = GraspExecutor.for_planning(spec)
    start = executor.ik.forward(np.asarray(spec.rest_arm_q, dtype=np.float64))
    wrist = start.copy()
    wrist[:3, 3] += (0.2, 0.0, -0.1)
    grasp = HandPose(wrist, np.clip(0.8, spec.hand_lower, spec.hand_upper))
    measured = np.asarray(spec.hand_lower, dtype=np.float64) - 1e-4  # the solver's overshoot
    hands = np.stack([t.hand for t in executor.plan(grasp, start, measured)])
    assert np.all(hands >= np.asarray(spec.hand_lower)) and np.all(
        hands <= np.asarray(spec.hand_upper))


def test_an_executor_that_only_plans_refuses_to_execute() -> None:
    from policies.errors import PolicyInputError
    from policies.grasp.hand_pose import HandPose
    from sim.robots.specs import get_robot_spec

    spec = get_robot_spec("xarm7_ability")
    executor = GraspExecutor.for_planning(spec)
    grasp = HandPose(executor.ik.forward(np.asarray(spec.rest_arm_q, dtype=np.float64)),
                     np.zeros(len(spec.hand_joint_names)))
    with pytest.raises(PolicyInputError, match="only plans"):
        executor.execute(grasp)
