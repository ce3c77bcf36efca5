"""TeleopMode: the human's side every mode shares, on the real simulator."""

from __future__ import annotations

import numpy as np
import pytest

from protocol import IntentKind
from server.arbiter import Action, Signal, Transition
from server.worker.control import SessionControl
from server.worker.events import GraspHandOver
from server.worker.modes import MODES, ModeError, StepInput, TeleopMode, mode_class
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Operator


def teleop(cell: Workcell) -> tuple[TeleopMode, SessionControl]:
    scene = Scene(cell)
    scene.reset(3, {})
    mode = TeleopMode(TeleopMapper(cell.spec, 1.0 / cell.control_hz), scene)
    mode.begin_episode(cell.camera_in_base())
    return mode, SessionControl(mode, ignore)


def ignore(transition: Transition, hand_over: GraspHandOver | None) -> None:
    """An announcement nobody needs in these tests."""


def test_the_human_drives_arm_and_hand_and_a_hold_keeps_the_targets(pick_place: Workcell
                                                                    ) -> None:
    mode, control = teleop(pick_place)
    n_arm, n_hand = len(pick_place.spec.arm_joint_names), len(pick_place.spec.hand_joint_names)
    sample = Operator().controller([0.0, 0.0, 0.0], grip=1.0, trigger=1.0)
    held = mode.propose(StepInput(sample, Signal.INPUT_FRESH), control)  # nobody drives yet
    assert held.applied is None
    np.testing.assert_array_equal(held.action, mode.scene.obs.arm_q.tolist()
                                  + mode.scene.obs.hand_q.tolist())
    control.judge_input(Signal.INPUT_FRESH)
    driven = mode.propose(StepInput(sample, Signal.INPUT_FRESH), control)
    assert driven.applied is sample and driven.arm.shape == (n_arm,)
    assert driven.hand.shape == (n_hand,)
    assert not np.allclose(driven.hand, held.hand)  # the pressed trigger closes the hand
    np.testing.assert_array_equal(mode.hold().action, driven.action)


def test_teleop_raises_no_signal_of_its_own_and_adds_nothing_to_the_record(pick_place: Workcell
                                                                           ) -> None:
    mode, control = teleop(pick_place)
    for intent in (IntentKind.REQUEST_GRASP, IntentKind.TAKE_OVER, IntentKind.HAND_BACK):
        assert mode.intent_signal(intent) is None
    assert mode.annotate(control) == StepAnnotation()
    assert (mode.switch_prob, mode.versions(), mode.timings()) == (None, None, None)


def test_a_policy_action_is_not_teleops_to_perform(pick_place: Workcell) -> None:
    mode, _ = teleop(pick_place)
    with pytest.raises(ModeError, match="'teleop' cannot start_grasp"):
        mode.perform(Action.START_GRASP)


def test_every_mode_the_arbiter_has_a_table_for_has_a_class() -> None:
    from server.arbiter import AVAILABLE_MODES, UnknownModeError

    assert set(MODES) == set(AVAILABLE_MODES)
    assert all(mode_class(name).name == name for name in AVAILABLE_MODES)
    with pytest.raises(UnknownModeError, match="available: teleop"):
        mode_class("rewind")
