"""SteppedGrasp: the session's grasp is the executor's grasp, one tick per call; plus what only a
session needs (timeout, IK failure, the last command)."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from policies.geometry import pose7_to_matrix
from policies.grasp.executor import GraspExecutor
from policies.grasp.scene import reset_for_grasping
from policies.grasp.synthesis import sample_grasp
from server.worker.assist.grasp_controller import GraspSetupError, SteppedGrasp
from sim.workcell import Observation, Workcell
from tests.policies.grasp.test_executor import SIDE_GRASP
from tests.policies.grasp.test_stepper import (
    SPEC,
    grasp_below_start,
    make_executor,
    observation,
    start_palm,
)


class RecordingWorkcell:
    """A workcell that remembers the actions it was stepped with (the executor's view of one)."""

    def __init__(self, cell: Workcell) -> None:
        self.cell, self.spec, self.actions = cell, cell.spec, []

    def observe(self) -> Observation:
        return self.cell.observe()

    def step(self, action: np.ndarray) -> Observation:
        self.actions.append(np.asarray(action, dtype=np.float64).copy())
        return self.cell.step(action)


@pytest.fixture(scope="module")
def workcell() -> Iterator[Workcell]:
    with Workcell("pick_place") as cell:
        yield cell


def side_grasp_of_the_can(workcell: Workcell):  # type: ignore[no-untyped-def]
    from sim.objects import get_object
    from sim.objects.meshes import object_mesh

    obs = reset_for_grasping(workcell, 0, "cylinder_00")
    pose = pose7_to_matrix(obs.objects["cylinder_00"])
    vertices = np.asarray(object_mesh(get_object("cylinder_00")).vertices) + pose[:3, 3]
    return obs, sample_grasp(np.random.default_rng(0), pose, vertices, SIDE_GRASP)


def test_a_session_grasp_sends_the_executors_actions_and_reaches_its_outcome(workcell) -> None:
    recorder = RecordingWorkcell(workcell)
    _, grasp = side_grasp_of_the_can(workcell)
    outcome = GraspExecutor(recorder).execute(grasp, "cylinder_00")  # type: ignore[arg-type]
    assert outcome.success, outcome

    obs, grasp = side_grasp_of_the_can(workcell)  # the same scene again
    shaper = GraspExecutor(workcell)
    stepped = SteppedGrasp(shaper, shaper.ik, grasp, obs, "cylinder_00",
                           control_dt=1.0 / workcell.control_hz)
    phases, actions = [], []
    while not (tick := stepped.step(obs)).done:
        assert tick.action is not None
        actions.append(tick.action)
        phases.append(stepped.phase)
        np.testing.assert_array_equal(stepped.command, tick.action)
        obs = workcell.step(tick.action)
    assert (tick.success, tick.reason) == (True, "lifted")
    assert len(actions) == len(recorder.actions) == outcome.steps
    np.testing.assert_array_equal(np.array(actions), np.array(recorder.actions))
    assert [p for i, p in enumerate(phases) if i == 0 or phases[i - 1] != p] == [
        "transit", "approach", "close", "lift"]


def test_a_grasp_that_runs_too_long_times_out() -> None:
    shaper = make_executor()
    start = observation(shaper, start_palm(shaper))
    stepped = SteppedGrasp(shaper, shaper.ik, grasp_below_start(shaper), start, "can",
                           control_dt=shaper.dt, timeout_s=5 * shaper.dt)
    ticks = [stepped.step(start) for _ in range(6)]
    assert all(t.action is not None and not t.done for t in ticks[:5])
    assert (ticks[5].done, ticks[5].success, ticks[5].reason) == (True, False, "timeout")


def test_an_ik_failure_ends_the_grasp_and_keeps_the_last_command() -> None:
    shaper = make_executor()
    start = observation(shaper, start_palm(shaper))
    stepped = SteppedGrasp(shaper, shaper.ik, grasp_below_start(shaper), start, "can",
                           control_dt=shaper.dt)
    first = stepped.step(start)
    assert first.action is not None
    broken = observation(shaper, start_palm(shaper), arm_q=np.full(len(SPEC.arm_joint_names),
                                                                  np.nan))
    tick = stepped.step(broken)  # the IK refuses non-finite joints: a SimError
    assert (tick.done, tick.reason) == (True, "ik_failed")
    np.testing.assert_array_equal(stepped.command, first.action)


def test_a_control_period_other_than_the_plans_is_refused() -> None:
    shaper = make_executor()
    start = observation(shaper, start_palm(shaper))
    with pytest.raises(GraspSetupError, match="control period"):
        SteppedGrasp(shaper, shaper.ik, grasp_below_start(shaper), start, "can",
                     control_dt=shaper.dt / 2)
    with pytest.raises(GraspSetupError, match="timeout_s"):
        SteppedGrasp(shaper, shaper.ik, grasp_below_start(shaper), start, "can",
                     control_dt=shaper.dt, timeout_s=0.0)
