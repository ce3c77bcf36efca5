"""GraspRun: the executor's plan plus closed-loop arrival, one tick at a time. The plan and the
IK are real; the observations are built here, so each test puts the measured palm where it needs
it (arrived, lagging, never there) without a simulator."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from policies.errors import PolicyInputError
from policies.geometry import matrix_to_pose7
from policies.grasp.executor import ExecutorConfig, GraspExecutor, GraspTarget
from policies.grasp.hand_pose import HandPose
from policies.grasp.stepper import GraspRun
from sim.robots.specs import get_robot_spec
from sim.workcell import Observation

SPEC = get_robot_spec("xarm7_ability")
OBJECT_START = np.array([0.45, 0.0, 0.05, 1.0, 0.0, 0.0, 0.0])


def make_executor(**config: object) -> GraspExecutor:
    return GraspExecutor.for_planning(SPEC, config=ExecutorConfig(**config))  # type: ignore[arg-type]


def observation(executor: GraspExecutor, palm: np.ndarray, arm_q: np.ndarray | None = None,
                object_pose: np.ndarray = OBJECT_START) -> Observation:
    arm = np.asarray(SPEC.rest_arm_q if arm_q is None else arm_q, dtype=np.float64)
    hand = np.asarray(SPEC.rest_hand_q, dtype=np.float64)
    return Observation(
        step=0, sim_time=0.0, joint_names=list(SPEC.arm_joint_names + SPEC.hand_joint_names),
        qpos=np.concatenate([arm, hand]), qvel=np.zeros(len(arm) + len(hand)), arm_q=arm,
        hand_q=hand, ee_pose=matrix_to_pose7(palm), objects={"can": np.asarray(object_pose)},
        target_object="can", goal_pose=None, success=False, failure=None)


def start_palm(executor: GraspExecutor) -> np.ndarray:
    return executor.ik.forward(np.asarray(SPEC.rest_arm_q, dtype=np.float64))


def grasp_below_start(executor: GraspExecutor) -> HandPose:
    wrist = start_palm(executor)
    wrist[:3, 3] += (0.05, 0.1, -0.15)
    return HandPose(wrist, np.full(len(SPEC.hand_joint_names), 0.8))


def drive(
    run: GraspRun, executor: GraspExecutor, palm_after: Callable[[int, GraspTarget], np.ndarray]
) -> list[GraspTarget]:
    """Step `run` to its end; the palm measured after tick k is `palm_after(k, target_k)`."""
    targets: list[GraspTarget] = []
    obs = observation(executor, start_palm(executor))
    while (target := run.next_target(obs)) is not None:
        targets.append(target)
        obs = observation(executor, palm_after(len(targets) - 1, target))
        assert len(targets) < 2000, "the run does not end"
    return targets


def plan_of(executor: GraspExecutor, grasp: HandPose) -> list[GraspTarget]:
    return list(executor.plan(grasp, start_palm(executor), np.asarray(SPEC.rest_hand_q)))


def with_holds(plan: list[GraspTarget], holds: dict[str, int]) -> list[GraspTarget]:
    """`plan` with the last target of each phase in `holds` repeated that many times."""
    out: list[GraspTarget] = []
    for index, target in enumerate(plan):
        out.append(target)
        if index + 1 < len(plan) and plan[index + 1].phase != target.phase:
            out.extend([target] * holds.get(target.phase, 0))
    return out


def assert_same_targets(got: list[GraspTarget], want: list[GraspTarget]) -> None:
    assert [t.phase for t in got] == [t.phase for t in want]
    for a, b in zip(got, want, strict=True):
        np.testing.assert_allclose(a.palm, b.palm, atol=1e-12)
        np.testing.assert_allclose(a.hand, b.hand, atol=1e-12)


def test_a_palm_that_tracks_the_plan_gets_the_plan_and_no_holds() -> None:
    executor = make_executor()
    grasp = grasp_below_start(executor)
    run = GraspRun(executor, grasp, observation(executor, start_palm(executor)), "can")
    targets = drive(run, executor, lambda _, target: target.palm)
    plan = plan_of(executor, grasp)
    assert_same_targets(targets, plan)
    assert run.steps == len(plan)
    assert run.phase_steps == {p: sum(t.phase == p for t in plan)
                               for p in ("transit", "approach", "close", "lift")}


def test_a_palm_that_never_arrives_is_held_max_arrival_steps_at_each_arrival_phase() -> None:
    executor = make_executor(max_arrival_steps=5, arrival_phases=("transit", "approach"))
    grasp = grasp_below_start(executor)
    run = GraspRun(executor, grasp, observation(executor, start_palm(executor)), "can")
    start = start_palm(executor)
    targets = drive(run, executor, lambda *_: start)
    expected = with_holds(plan_of(executor, grasp), {"transit": 5, "approach": 5})
    assert_same_targets(targets, expected)
    assert run.steps == len(expected)


def test_the_hold_ends_on_the_tick_the_palm_arrives() -> None:
    executor = make_executor(max_arrival_steps=40)
    grasp = grasp_below_start(executor)
    plan = plan_of(executor, grasp)
    end_of_transit = max(i for i, t in enumerate(plan) if t.phase == "transit")
    run = GraspRun(executor, grasp, observation(executor, start_palm(executor)), "can")
    lag = 3  # the palm reaches the pre-grasp 3 ticks after it was first commanded there

    def palm_after(k: int, target: GraspTarget) -> np.ndarray:
        if end_of_transit <= k < end_of_transit + lag:
            lagging = target.palm.copy()
            lagging[0, 3] += 0.01  # 10 mm short: not arrived
            return lagging
        return target.palm

    targets = drive(run, executor, palm_after)
    assert_same_targets(targets, with_holds(plan, {"transit": lag}))
    assert run.phase_steps["transit"] == sum(t.phase == "transit" for t in plan) + lag


def test_phases_outside_arrival_phases_are_never_held() -> None:
    executor = make_executor(arrival_phases=(), max_arrival_steps=5)
    grasp = grasp_below_start(executor)
    run = GraspRun(executor, grasp, observation(executor, start_palm(executor)), "can")
    start = start_palm(executor)
    assert len(drive(run, executor, lambda *_: start)) == len(plan_of(executor, grasp))


@pytest.mark.parametrize("from_measured", [True, False])
def test_action_is_one_ik_step_towards_the_target_from_the_configured_seed(from_measured: bool
                                                                           ) -> None:
    executor = make_executor(ik_from_measured=from_measured)
    grasp = grasp_below_start(executor)
    palm = start_palm(executor)
    rest = np.asarray(SPEC.rest_arm_q, dtype=np.float64)
    run = GraspRun(executor, grasp, observation(executor, palm), "can")
    plan = plan_of(executor, grasp)
    first = run.action(observation(executor, palm))
    assert first is not None
    expected_arm = executor.ik.step(rest, plan[0].palm, executor.dt)
    np.testing.assert_allclose(first, np.concatenate([expected_arm, plan[0].hand]))
    measured = rest + 0.01  # the arm somewhere else than commanded
    second = run.action(observation(executor, palm, arm_q=measured))
    assert second is not None
    seed = measured if from_measured else expected_arm
    np.testing.assert_allclose(second[:7], executor.ik.step(seed, plan[1].palm, executor.dt))
    np.testing.assert_allclose(run.command, second[:7])


def test_judge_counts_the_ticks_and_sees_a_lift_only_in_the_hand() -> None:
    executor = make_executor()
    grasp = grasp_below_start(executor)
    run = GraspRun(executor, grasp, observation(executor, start_palm(executor)), "can")
    for _ in range(3):
        run.next_target(observation(executor, start_palm(executor)))
    palm = start_palm(executor)
    lifted = OBJECT_START.copy()
    lifted[:3] = palm[:3, 3] + (0.0, 0.0, -0.05)
    lifted[2] = OBJECT_START[2] + 0.1
    palm[2, 3] = lifted[2] + 0.05
    outcome = run.judge(observation(executor, palm, object_pose=lifted))
    assert (outcome.success, outcome.reason, outcome.steps) == (True, "lifted", 3)
    far = palm.copy()
    far[:3, 3] += 0.5
    assert run.judge(observation(executor, far, object_pose=lifted)).reason == "dropped"
    assert run.judge(observation(executor, palm)).reason == "not_lifted"


def test_an_unknown_target_object_is_refused() -> None:
    executor = make_executor()
    start = observation(executor, start_palm(executor))
    with pytest.raises(PolicyInputError, match="bowl"):
        GraspRun(executor, grasp_below_start(executor), start, "bowl")
