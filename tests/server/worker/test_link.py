"""OperatorLink: who is connected, with what device, and how their input is judged each step."""

from __future__ import annotations

from protocol import ControllerInput, DeviceInfo, HandInput, Pose
from server.arbiter import Signal
from server.worker.link import OperatorLink
from server.worker.messages import OperatorPresence, OperatorSample
from server.worker.teleop import TeleopMapper
from sim.robots.specs import get_robot_spec

STALE_S = 0.2


def link() -> OperatorLink:
    spec = get_robot_spec("xarm7_ability")
    return OperatorLink(TeleopMapper(spec, 1.0 / spec.control_hz), stale_s=STALE_S)


def controller(received_at: float) -> OperatorSample:
    return OperatorSample(ControllerInput(seq=1, t=0.0, pose=Pose(p=[0, 0, 0])), received_at)


def test_input_is_judged_fresh_stale_missing_or_gone() -> None:
    operator = link()
    assert operator.liveness(controller(10.0), now=10.0) == Signal.OPERATOR_LEFT
    operator.update(OperatorPresence(True, connection_id=1))
    assert operator.liveness(None, now=10.0) == Signal.NO_INPUT
    assert operator.liveness(controller(10.0), now=10.0 + STALE_S) == Signal.INPUT_FRESH
    assert operator.liveness(controller(10.0), now=10.01 + STALE_S) == Signal.INPUT_STALE
    keypoints = [[0.0, 0.0, 0.0]] * 21
    lost = HandInput(seq=2, t=0.0, wrist=Pose(p=[0, 0, 0]), keypoints=keypoints, confidence=0.1)
    assert operator.liveness(OperatorSample(lost, 10.0), now=10.0) == Signal.TRACKING_LOST


def test_a_new_connection_starts_with_the_clutch_unlatched() -> None:
    operator = link()
    assert operator.update(OperatorPresence(True, connection_id=1))
    operator.mapper.set_clutch_latch(True)
    assert not operator.update(OperatorPresence(True, connection_id=1))  # the same one again
    assert operator.mapper.clutch_wanted(controller(0.0))
    device = DeviceInfo(seq=1, t=0.0, kind="gamepad", frame="z_up")
    assert operator.update(OperatorPresence(True, device=device, connection_id=2))
    assert not operator.mapper.clutch_wanted(controller(0.0))  # the latch did not carry over
    assert (operator.device_kind, operator.mapper.frame) == ("gamepad", "z_up")
    operator.update(OperatorPresence(False, connection_id=1))  # an old connection leaving
    assert operator.connected
    operator.update(OperatorPresence(False, connection_id=2))
    assert not operator.connected
