"""SessionControl with real modes on the real simulator: each transition performs its declared
actions through the mode, and an action's answer goes back through the arbiter's table."""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
import pytest

from policies.errors import NoFeasibleGraspError
from server.arbiter import Action, ControlState, Signal, Transition
from server.worker.assist.controller import AssistController
from server.worker.assist.planner import HeuristicGraspPlanner, PlannedGrasp
from server.worker.control import ControlLoopError, SessionControl
from server.worker.events import GraspHandOver
from server.worker.modes import (
    ActionResult,
    AssistManualMode,
    ControlMode,
    StepInput,
    TeleopMode,
)
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Operator

Announced = list[tuple[str, str, str, GraspHandOver | None]]


class NoGrasp(HeuristicGraspPlanner):
    version = "test:no_grasp"

    def plan(self, points: np.ndarray, operator_palm: np.ndarray, arm_q: np.ndarray
             ) -> PlannedGrasp:
        raise NoFeasibleGraspError("nothing fits")


def build(cell: Workcell, make: Callable[[TeleopMapper, Scene], ControlMode]
          ) -> tuple[SessionControl, ControlMode, Announced]:
    scene = Scene(cell, policy_points=64)
    scene.reset(2, {})
    mapper = TeleopMapper(cell.spec, 1.0 / cell.control_hz)
    mode = make(mapper, scene)
    mode.begin_episode(cell.camera_in_base())
    announced: Announced = []

    def announce(transition: Transition, hand_over: GraspHandOver | None) -> None:
        announced.append((transition.source.value, transition.target.value, transition.trigger,
                          hand_over))

    return SessionControl(mode, announce), mode, announced


def teleop(mapper: TeleopMapper, scene: Scene) -> ControlMode:
    return TeleopMode(mapper, scene)


def assisted(planner: HeuristicGraspPlanner) -> Callable[[TeleopMapper, Scene], ControlMode]:
    def make(mapper: TeleopMapper, scene: Scene) -> ControlMode:
        return AssistManualMode(mapper, scene, AssistController(scene.workcell.spec, planner))
    return make


def test_a_hold_opens_the_clutch_the_human_had_engaged(pick_place: Workcell) -> None:
    control, mode, announced = build(pick_place, teleop)
    control.judge_input(Signal.INPUT_FRESH)
    control.judge_input(Signal.INPUT_FRESH)  # already driving: nothing to announce
    assert announced == [("hold", "human", "manual", None)]
    sample = Operator().controller([0.0, 0.0, 0.0], grip=1.0)
    mode.propose(StepInput(sample, Signal.INPUT_FRESH), control)
    assert mode.mapper.clutch_engaged
    control.judge_input(Signal.INPUT_STALE)
    assert announced[-1] == ("human", "hold", "failure:stale_input", None)
    assert not mode.mapper.clutch_engaged  # OPEN_CLUTCH: the next engage re-anchors


def test_a_grasp_that_cannot_be_planned_fails_through_the_table(pick_place: Workcell) -> None:
    control, mode, announced = build(pick_place, assisted(NoGrasp()))
    control.judge_input(Signal.INPUT_FRESH)
    control.raise_signal(Signal.GRASP_REQUESTED)
    # START_GRASP answered GRASP_FAILED; the table's (POLICY_GRASP, GRASP_FAILED) row hands
    # back, after the hand-over itself was announced with what the planner found.
    assert [a[:3] for a in announced[1:]] == [("human", "policy:grasp", "manual"),
                                              ("policy:grasp", "human", "failure:no_candidate")]
    hand_over = announced[1][3]
    assert hand_over is not None and hand_over.grasp is None and announced[2][3] is None
    assert control.state == ControlState.HUMAN
    assert isinstance(mode, AssistManualMode) and mode.assist.grasp is None


def test_the_human_given_control_back_is_judged_at_once(pick_place: Workcell) -> None:
    control, mode, announced = build(pick_place, assisted(HeuristicGraspPlanner()))
    control.judge_input(Signal.INPUT_FRESH)
    control.raise_signal(Signal.GRASP_REQUESTED)
    assert control.state == ControlState.POLICY_GRASP
    hand_over = announced[-1][3]
    assert hand_over is not None and hand_over.grasp is not None and len(hand_over.grasp) == 13
    control.forget_input()
    control.judge_input(Signal.NO_INPUT)  # the policy needs no input: nothing changes
    assert control.state == ControlState.POLICY_GRASP and len(announced) == 2
    control.raise_signal(Signal.GRASP_FAILED, "not_lifted")
    # HUMAN's JUDGE_INPUT answered this step's judgement: the human is not driving.
    assert [a[:3] for a in announced[2:]] == [("policy:grasp", "human", "failure:not_lifted"),
                                              ("human", "hold", "failure:no_input")]
    arm = len(pick_place.spec.arm_joint_names)
    np.testing.assert_array_equal(mode.mapper.hold()[:arm], mode.scene.obs.arm_q)  # adopted


def test_outside_a_step_the_input_is_left_to_the_step(pick_place: Workcell) -> None:
    """Intents come before a step judges the input: a take-over by button is announced alone;
    the step that follows judges the input as it always does."""
    control, _, announced = build(pick_place, assisted(HeuristicGraspPlanner()))
    control.judge_input(Signal.INPUT_FRESH)
    control.raise_signal(Signal.GRASP_REQUESTED)
    control.forget_input()
    control.raise_signal(Signal.TAKE_OVER_BUTTON)
    assert [a[:3] for a in announced[2:]] == [("policy:grasp", "human", "takeover:button")]
    control.judge_input(Signal.INPUT_STALE)
    assert announced[-1][:3] == ("human", "hold", "failure:stale_input")


def test_an_answer_the_table_does_not_declare_is_refused(pick_place: Workcell) -> None:
    class AnswersBack(TeleopMode):
        def actions(self) -> Mapping[Action, Callable[[], ActionResult]]:
            return {**super().actions(),
                    Action.OPEN_CLUTCH: lambda: ActionResult(Signal.INPUT_FRESH)}

    control, _, _ = build(pick_place, AnswersBack)
    control.judge_input(Signal.INPUT_FRESH)
    with pytest.raises(ControlLoopError, match="open_clutch answered input_fresh"):
        control.judge_input(Signal.INPUT_STALE)


def test_a_new_episode_starts_in_a_hold(pick_place: Workcell) -> None:
    control, _, announced = build(pick_place, teleop)
    control.judge_input(Signal.INPUT_FRESH)
    control.restart()
    assert (control.source, control.trigger) == ("hold", "failure:no_input")
    assert len(announced) == 1  # a fresh arbiter is no transition
