"""TeleopMapper: device motion -> arm through clutch + IK; trigger/keypoints/pinch -> hand."""

from __future__ import annotations

import time

import numpy as np
import pytest

from protocol import ControllerInput, HandInput, Pose
from server.worker.messages import OperatorSample
from server.worker.teleop import TeleopMapper
from sim.robots.specs import get_robot_spec
from sim.teleop.synthetic_hand import synthetic_hand


def controller(p: list[float], grip: float = 1.0, trigger: float = 0.0) -> OperatorSample:
    return OperatorSample(ControllerInput(seq=1, t=0.0, pose=Pose(p=p), grip=grip,
                                          trigger=trigger), time.monotonic())


def hand(closure: float, p: list[float] | None = None, pinch: float | None = None
         ) -> OperatorSample:
    keypoints = synthetic_hand(closure).tolist()
    return OperatorSample(HandInput(seq=1, t=0.0, wrist=Pose(p=p or [0.0, 0.0, 0.0]),
                                    keypoints=keypoints, pinch=pinch), time.monotonic())


@pytest.fixture(scope="module")
def xarm() -> TeleopMapper:
    spec = get_robot_spec("xarm7_ability")
    return TeleopMapper(spec, spec.control_dt)


def fresh(mapper: TeleopMapper) -> TeleopMapper:
    spec = mapper.spec
    mapper.reset(np.array(spec.rest_arm_q), np.array(spec.rest_hand_q))
    mapper.set_device_frame("y_up")
    return mapper


def ee_position(mapper: TeleopMapper, action: np.ndarray) -> np.ndarray:
    return mapper.ik.forward(action[:7])[:3, 3]


def drive(mapper: TeleopMapper, sample_at, steps: int = 40) -> np.ndarray:
    action = mapper.hold()
    for i in range(steps):
        action = mapper.apply(sample_at(min(1.0, i / (steps / 2))))
        mapper.observe(action[:7])  # a perfect joint controller
    return action


@pytest.mark.parametrize(("frame", "device_delta", "base_delta"), [
    ("y_up", [0.0, 0.0, -0.05], [0.05, 0.0, 0.0]),  # OpenXR forward (-z) = robot forward
    ("y_up", [-0.05, 0.0, 0.0], [0.0, 0.05, 0.0]),  # OpenXR left (-x) = robot left (+y)
    ("y_up", [0.0, 0.05, 0.0], [0.0, 0.0, 0.05]),  # OpenXR up = robot up
    ("z_up", [0.05, 0.0, 0.0], [0.05, 0.0, 0.0]),  # robotics frame: the same axes
])
def test_device_motion_moves_the_ee_along_the_aligned_axis(xarm, frame, device_delta,
                                                           base_delta) -> None:
    mapper = fresh(xarm)
    mapper.set_device_frame(frame)
    start = ee_position(mapper, mapper.hold())
    action = drive(mapper, lambda s: controller([s * d for d in device_delta]))
    np.testing.assert_allclose(ee_position(mapper, action) - start, base_delta, atol=3e-3)


def test_without_grip_or_latch_the_arm_holds(xarm) -> None:
    mapper = fresh(xarm)
    before = mapper.hold()
    action = drive(mapper, lambda s: controller([0.0, 0.1 * s, 0.0], grip=0.0))
    np.testing.assert_allclose(action[:7], before[:7])
    assert not mapper.clutch_engaged


def test_a_clutch_intent_latches_for_a_tracked_hand_until_released(xarm) -> None:
    mapper = fresh(xarm)
    start = ee_position(mapper, mapper.hold())
    mapper.set_clutch_latch(True)
    action = drive(mapper, lambda s: hand(0.0, [0.0, 0.04 * s, 0.0]))
    assert ee_position(mapper, action)[2] - start[2] == pytest.approx(0.04, abs=3e-3)
    mapper.set_clutch_latch(False)
    frozen = drive(mapper, lambda s: hand(0.0, [0.0, -0.1 * s, 0.0]), steps=10)
    np.testing.assert_allclose(frozen[:7], action[:7])
    mapper.set_clutch_latch(True)
    mapper.forget_operator()  # a new connection: the latch does not carry over
    drive(mapper, lambda s: hand(0.0), steps=2)
    assert not mapper.clutch_engaged


def test_re_engaging_elsewhere_does_not_jump(xarm) -> None:
    mapper = fresh(xarm)
    drive(mapper, lambda s: controller([0.0, 0.03 * s, 0.0]))
    mapper.open_clutch()  # a hold
    before = ee_position(mapper, mapper.hold())
    action = mapper.apply(controller([0.3, -0.2, 0.5]))  # the hand is somewhere else now
    np.testing.assert_allclose(ee_position(mapper, action), before, atol=1e-3)


def test_trigger_closes_the_ability_hand_monotonically(xarm) -> None:
    mapper = fresh(xarm)
    fingers = [mapper.apply(controller([0, 0, 0], grip=0.0, trigger=t))[8:12]
               for t in (0.0, 0.5, 1.0)]
    assert np.all(np.diff(np.array(fingers), axis=0) > 0)


def test_tracked_keypoints_retarget_open_and_closed_hands(xarm) -> None:
    mapper = fresh(xarm)
    open_q = drive(mapper, lambda s: hand(0.0), steps=10)[7:]
    closed_q = drive(mapper, lambda s: hand(1.0), steps=10)[7:]
    assert np.all(closed_q[1:5] > open_q[1:5] + 0.5)  # index..pinky q1 curl


def test_a_pinch_drives_the_panda_gripper() -> None:
    spec = get_robot_spec("panda")
    mapper = TeleopMapper(spec, spec.control_dt)
    mapper.reset(np.array(spec.rest_arm_q), np.array(spec.rest_hand_q))
    assert mapper.apply(hand(0.0, pinch=0.0))[7] == pytest.approx(0.04)
    assert mapper.apply(hand(0.0, pinch=1.0))[7] == pytest.approx(0.0, abs=1e-6)
    open_fingers = mapper.apply(hand(0.0))[7]  # no device pinch: fingertip distance
    assert open_fingers > 0.02
