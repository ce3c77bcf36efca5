"""The assisted modes on the real simulator: the hand-over actions they perform, the signals they
raise, what they propose and record. The grasp planner is the top-down heuristic (no trained
checkpoint needed); the switcher is the shipped one."""

from __future__ import annotations

import numpy as np
import pytest

from policies.checkpoints import default_checkpoint_path
from policies.switcher.detector import SwitchDetector
from protocol import IntentKind
from server.arbiter import Action, ControlState, Signal, Transition
from server.worker.assist.controller import AssistController
from server.worker.assist.planner import HeuristicGraspPlanner
from server.worker.control import SessionControl
from server.worker.events import GraspHandOver, PolicyVersions
from server.worker.modes import AssistedMode, AssistManualMode, AssistNeuralMode, StepInput
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Operator

STILL = [0.0, 0.0, 0.0]


def assisted(cell: Workcell, cls: type[AssistedMode] = AssistManualMode,
             detector: SwitchDetector | None = None
             ) -> tuple[AssistedMode, SessionControl, list[Transition]]:
    scene = Scene(cell, policy_points=64)
    scene.reset(2, {})
    mapper = TeleopMapper(cell.spec, 1.0 / cell.control_hz)
    mode = cls(mapper, scene, AssistController(cell.spec, HeuristicGraspPlanner(), detector))
    mode.begin_episode(cell.camera_in_base())
    transitions: list[Transition] = []

    def announce(transition: Transition, hand_over: GraspHandOver | None) -> None:
        transitions.append(transition)

    control = SessionControl(mode, announce)
    control.judge_input(Signal.INPUT_FRESH)
    return mode, control, transitions


def step(mode: AssistedMode, control: SessionControl) -> None:
    """One control step as the loop takes it, with no operator input (nor a recording)."""
    proposal = mode.propose(StepInput(None, Signal.NO_INPUT), control)
    obs = mode.scene.step(proposal.action)
    mode.mapper.observe(obs.arm_q)


def test_operator_intents_raise_the_hand_over_signals(pick_place: Workcell) -> None:
    mode, _, _ = assisted(pick_place)
    assert [mode.intent_signal(i) for i in (IntentKind.REQUEST_GRASP, IntentKind.TAKE_OVER,
                                            IntentKind.HAND_BACK, IntentKind.RESET)] == [
        Signal.GRASP_REQUESTED, Signal.TAKE_OVER_BUTTON, Signal.HAND_RELEASED, None]


def test_while_the_policy_drives_it_proposes_and_every_step_records_its_grasp(
        pick_place: Workcell) -> None:
    mode, control, _ = assisted(pick_place)
    assert mode.annotate(control).policy_proposal is None  # nothing planned yet
    control.raise_signal(Signal.GRASP_REQUESTED)  # START_GRASP plans and starts the policy
    assert control.state == ControlState.POLICY_GRASP and mode.assist.grasp is not None
    sample = Operator().controller(STILL)
    proposal = mode.propose(StepInput(sample, Signal.INPUT_FRESH), control)
    assert proposal.applied is None  # the operator's input is not what moves the robot
    annotation = mode.annotate(control)
    assert annotation.policy_proposal is not None and annotation.policy_proposal.shape == (13,)
    assert annotation.policy_version == "heuristic:top_down"
    assert mode.versions() == PolicyVersions("heuristic:top_down", None, None)


def test_a_take_over_leaves_the_robot_where_the_policy_left_it(pick_place: Workcell) -> None:
    mode, control, _ = assisted(pick_place)
    control.raise_signal(Signal.GRASP_REQUESTED)
    for _ in range(8):
        step(mode, control)
    grasp = mode.assist.grasp
    assert grasp is not None
    control.raise_signal(Signal.TAKE_OVER_BUTTON)  # exit: ADOPT_POLICY_TARGETS, STOP_GRASP
    n_arm = len(pick_place.spec.arm_joint_names)
    held = mode.hold().action
    np.testing.assert_array_equal(held[:n_arm], mode.scene.obs.arm_q)  # where the arm IS
    np.testing.assert_array_equal(held[n_arm:], grasp.hand_cmd)  # the policy's hand
    assert mode.assist.grasp is None and not mode.mapper.clutch_engaged


def test_a_held_grasp_keeps_the_hand_until_the_operator_lets_go(pick_place: Workcell) -> None:
    mode, control, _ = assisted(pick_place)
    control.raise_signal(Signal.GRASP_REQUESTED)
    for _ in range(8):
        step(mode, control)
    grasp = mode.assist.grasp
    assert grasp is not None
    control.raise_signal(Signal.GRASP_SUCCEEDED)  # what the policy raises once it lifted
    assert control.state == ControlState.GRASP_HELD
    open_hand = Operator().controller(STILL, trigger=0.0)
    n_arm = len(pick_place.spec.arm_joint_names)
    proposal = mode.propose(StepInput(open_hand, Signal.INPUT_FRESH), control)
    assert proposal.applied is open_hand  # the human drives the arm ...
    np.testing.assert_array_equal(proposal.hand, grasp.hand_cmd)  # ... not the hand
    control.raise_signal(Signal.HAND_RELEASED)  # FREE_HAND
    freed = mode.propose(StepInput(open_hand, Signal.INPUT_FRESH), control)
    assert not np.allclose(freed.hand, grasp.hand_cmd)
    np.testing.assert_array_equal(freed.hand, mode.mapper.trigger.hand_q(0.0))
    assert freed.arm.shape == (n_arm,)


@pytest.fixture(scope="module")
def eager_switcher() -> SwitchDetector:
    """The shipped switcher with a threshold any probability crosses."""
    return SwitchDetector.load(default_checkpoint_path("switcher"), threshold=1e-6)


def test_the_manual_modes_switcher_labels_and_the_neural_modes_hands_over(
        pick_place: Workcell, eager_switcher: SwitchDetector) -> None:
    for cls, handed_over in ((AssistManualMode, False), (AssistNeuralMode, True)):
        eager_switcher.reset()
        mode, control, transitions = assisted(pick_place, cls, eager_switcher)
        sample = Operator().controller(STILL)
        for _ in range(5):
            mode.raise_signals(StepInput(sample, Signal.INPUT_FRESH), control)
            if eager_switcher.fired_at is not None:
                break
        assert eager_switcher.fired_at is not None and mode.switch_prob is not None
        assert mode.annotate(control).switch_prob == mode.switch_prob
        assert (control.state == ControlState.POLICY_GRASP) == handed_over, cls.name
        if handed_over:
            assert transitions[-1].trigger == "switcher"
        mode.perform(Action.REARM_SWITCHER)  # what a release does: the switcher may fire again
        assert eager_switcher.fired_at is None
    versions = mode.versions()
    assert versions.switcher_version == eager_switcher.version
    assert versions.switch_threshold == pytest.approx(1e-6)
