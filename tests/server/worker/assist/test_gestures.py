"""Release and motion-takeover detection, and the teleop mapper's held hand."""

from __future__ import annotations

import time

import numpy as np

from protocol import ControllerInput, Pose
from server.worker.assist.gestures import MotionTakeover, ReleaseDetector
from server.worker.messages import OperatorSample
from server.worker.teleop import TeleopMapper
from sim.robots.specs import get_robot_spec


def test_release_needs_a_press_then_an_open() -> None:
    detector = ReleaseDetector()
    assert [detector.update(c) for c in (0.0, 0.1, 0.0)] == [False] * 3  # open all along
    assert [detector.update(c) for c in (0.8, 0.5, 0.2)] == [False, False, True]
    assert not detector.update(0.0)  # once per press


def test_motion_takeover_only_counts_clutched_motion() -> None:
    detector = MotionTakeover(threshold_m=0.05)
    assert not detector.update(np.zeros(3), clutched=False)
    assert not detector.update(np.array([0.5, 0, 0]), clutched=False)
    assert not detector.update(np.array([0.5, 0, 0]), clutched=True)  # anchors here
    assert not detector.update(np.array([0.54, 0, 0]), clutched=True)
    assert detector.update(np.array([0.56, 0, 0]), clutched=True)


def test_a_held_hand_ignores_the_trigger_until_freed() -> None:
    spec = get_robot_spec("xarm7_ability")
    mapper = TeleopMapper(spec, 1.0 / spec.control_hz)
    n_arm = len(spec.arm_joint_names)
    grasp = np.linspace(0.2, 1.0, len(spec.hand_joint_names))
    mapper.adopt(np.concatenate([np.asarray(spec.rest_arm_q), grasp]))
    mapper.hold_hand()  # the adopted (policy's) hand
    sample = OperatorSample(ControllerInput(seq=1, t=0.0, pose=Pose(p=[0, 0, 0]), grip=1.0,
                                            trigger=0.0), time.monotonic())
    np.testing.assert_allclose(mapper.apply(sample)[n_arm:], grasp)
    np.testing.assert_allclose(mapper.hold()[n_arm:], grasp)
    mapper.free_hand()
    assert not np.allclose(mapper.apply(sample)[n_arm:], grasp)  # the open trigger rules again
