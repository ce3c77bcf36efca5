"""CopilotMode on the real simulator with the shipped hand policy: the operator's fingers never
move the hand, the hand-over actions close and open it, the release gesture counts only while
the policy grips, and a fingertip-sensing glitch holds the hand's last command and says why."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from policies.hand.interface import HandPhase
from protocol import HandInput, IntentKind, Pose
from server.arbiter import ControlState, Signal, Transition
from server.worker.control import SessionControl
from server.worker.copilot.hand import CopilotHand
from server.worker.copilot.loading import load_hand_policy
from server.worker.events import GraspHandOver, PolicyVersions
from server.worker.messages import OperatorSample
from server.worker.modes import CopilotMode, StepInput
from server.worker.scene import Scene
from server.worker.teleop import TeleopMapper
from sim.contact_forces import MAX_PLAUSIBLE_FORCE_N, FingertipForces
from sim.hand_sensing import HandSensing
from sim.scripted.grasps import ability_cage_preshape
from sim.workcell import Workcell
from tests.server.worker.session_io import Operator

STILL = [0.0, 0.0, 0.0]


def copilot(cell: Workcell, policy: str = "learned"
            ) -> tuple[CopilotMode, SessionControl, list[Transition]]:
    scene = Scene(cell, policy_points=64)
    scene.reset(5, {})
    mapper = TeleopMapper(cell.spec, 1.0 / cell.control_hz)
    mode = CopilotMode(mapper, scene, CopilotHand(load_hand_policy("copilot", cell.robot,
                                                                   policy)))
    mode.begin_episode(cell.camera_in_base())
    transitions: list[Transition] = []

    def announce(transition: Transition, hand_over: GraspHandOver | None) -> None:
        transitions.append(transition)

    control = SessionControl(mode, announce)
    control.judge_input(Signal.INPUT_FRESH)
    return mode, control, transitions


def step(mode: CopilotMode, control: SessionControl, sample: OperatorSample | None = None
         ) -> np.ndarray:
    """One control step as the loop takes it; returns the hand targets it applied."""
    liveness = Signal.NO_INPUT if sample is None else Signal.INPUT_FRESH
    given = StepInput(sample, liveness)
    mode.raise_signals(given, control)
    proposal = mode.propose(given, control)
    obs = mode.scene.step(proposal.action)
    mode.mapper.observe(obs.arm_q)
    return proposal.hand


def hand_sample(operator: Operator, pinch: float) -> OperatorSample:
    """A tracked hand with the given pinch (the release gesture's closure)."""
    operator.seq += 1
    message = HandInput(seq=operator.seq, t=float(operator.seq), wrist=Pose(p=STILL),
                        keypoints=[[0.0, 0.0, 0.0]] * 21, pinch=pinch)
    return OperatorSample(message, 0.0)


def test_intents_ask_for_a_grasp_or_hand_the_hand_back(pick_place: Workcell) -> None:
    mode, _, _ = copilot(pick_place)
    assert [mode.intent_signal(i) for i in (IntentKind.REQUEST_GRASP, IntentKind.HAND_BACK,
                                            IntentKind.TAKE_OVER, IntentKind.RESET)] == [
        Signal.GRASP_REQUESTED, Signal.HAND_RELEASED, None, None]


def test_the_operators_fingers_never_move_the_hand(pick_place: Workcell) -> None:
    mode, control, _ = copilot(pick_place)
    squeeze = Operator().controller(STILL, trigger=1.0)
    proposal = mode.propose(StepInput(squeeze, Signal.INPUT_FRESH), control)
    assert proposal.applied is squeeze  # the human drives the arm ...
    # ... not the hand, which waits at the cage grip's open posture (thumb opposed, fingers
    # straight), the grip operators come down onto an object with
    np.testing.assert_array_equal(mode.hand.open_posture, ability_cage_preshape())
    np.testing.assert_array_equal(proposal.hand, mode.hand.open_posture)
    assert not np.allclose(proposal.hand, mode.mapper.trigger.hand_q(1.0))
    assert mode.hand.phase is HandPhase.OPEN and control.state == ControlState.HUMAN


def test_a_request_closes_the_hand_and_the_release_gesture_opens_it(pick_place: Workcell
                                                                    ) -> None:
    mode, control, transitions = copilot(pick_place)
    operator = Operator()
    for pinch in (1.0, 0.0):  # the gesture means nothing while the hand is open
        step(mode, control, hand_sample(operator, pinch))
    assert control.state == ControlState.HUMAN
    opened = step(mode, control, hand_sample(operator, 0.0))
    control.raise_signal(Signal.GRASP_REQUESTED)  # START_HAND_GRASP
    assert control.state == ControlState.HAND_POLICY and mode.hand.phase is HandPhase.CLOSING
    closing = [step(mode, control, hand_sample(operator, 0.0)) for _ in range(10)]
    fingers = list(mode.hand.policy.hand.closing_indices[1:])  # type: ignore[attr-defined]
    assert closing[-1][fingers].mean() > opened[fingers].mean() + 0.1  # the fingers close
    step(mode, control, hand_sample(operator, 0.9))  # the operator closes their hand ...
    assert control.state == ControlState.HAND_POLICY
    step(mode, control, hand_sample(operator, 0.1))  # ... and opens it: RELEASE_HAND
    assert control.state == ControlState.HUMAN and mode.hand.phase is HandPhase.RELEASING
    assert [t.signal for t in transitions] == [Signal.INPUT_FRESH, Signal.GRASP_REQUESTED,
                                               Signal.HAND_RELEASED]
    for _ in range(12):
        released = step(mode, control, hand_sample(operator, 0.0))
    assert mode.hand.phase is HandPhase.OPEN
    np.testing.assert_allclose(released, opened)


def test_both_policies_version_the_steps_they_drive(pick_place: Workcell) -> None:
    for policy, version in (("learned", "hand@shipped+"), ("force-controller",
                                                           "force-controller(")):
        mode, control, _ = copilot(pick_place, policy)
        assert (mode.annotate(control).policy_version or "").startswith(version)
        assert mode.versions() == PolicyVersions(mode.hand.version, None)
        assert mode.switch_prob is None


def _glitched(reading: HandSensing, reason: str) -> HandSensing:
    tips = FingertipForces.invalid(reading.tips.links, reason)
    return replace(reading, tips=tips)


@pytest.mark.parametrize("reason", [
    "non-finite contact force on index_L2",
    f"contact force 3.2e+04 N on thumb_L2 is above the {MAX_PLAUSIBLE_FORCE_N:g} N plausible "
    "limit",
])
def test_a_sensing_glitch_holds_the_last_command_and_says_why(pick_place: Workcell,
                                                              monkeypatch: pytest.MonkeyPatch,
                                                              reason: str) -> None:
    mode, control, _ = copilot(pick_place)
    control.raise_signal(Signal.GRASP_REQUESTED)
    for _ in range(5):
        before = step(mode, control)
    sensor = mode.hand._sensor
    assert sensor is not None
    real = sensor.read
    monkeypatch.setattr(sensor, "read", lambda: _glitched(real(), reason))
    held = step(mode, control)
    np.testing.assert_array_equal(held, before)  # the last command, again
    assert mode.hand.last is not None and mode.hand.last.reason == (
        f"held the last command: {reason}")
    monkeypatch.setattr(sensor, "read", real)
    step(mode, control)
    assert mode.hand.last is not None and mode.hand.last.reason is None
