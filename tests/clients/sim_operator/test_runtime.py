"""The operator's body without a server: movement timing and the resting hand's stream."""

import asyncio

import numpy as np
import pytest

from clients.session import SessionClient
from clients.sim_operator.alignment import TrackingAlignment
from clients.sim_operator.devices import ControllerDevice, make_device
from clients.sim_operator.errors import SimOperatorError
from clients.sim_operator.min_jerk import PEAK_SPEED_FACTOR
from clients.sim_operator.runtime import OperatorRuntime
from clients.sim_operator.skill import EXPERT, NOVICE

OPENXR_TO_ROBOT = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def _runtime(skill=EXPERT, device: str = "controller") -> OperatorRuntime:
    client = SessionClient("http://127.0.0.1:9", "s", "t")  # never connected
    rng = np.random.default_rng(0)
    return OperatorRuntime(client, make_device(device, rng), skill,
                           TrackingAlignment(OPENXR_TO_ROBOT, 1.0), rng, rate_hz=30.0)


def test_movement_time_follows_fitts_and_respects_the_speed_cap() -> None:
    expert, novice = _runtime(EXPERT), _runtime(NOVICE)
    distances = [0.01, 0.05, 0.1, 0.3]
    times = [expert.movement_time(d, 0.0, 0.01) for d in distances]
    assert times == sorted(times)
    for d, t in zip(distances, times, strict=True):
        assert PEAK_SPEED_FACTOR * d / t <= EXPERT.max_speed_mps + 1e-9
        assert novice.movement_time(d, 0.0, 0.01) > t
    # A tighter target takes longer (Fitts), and a big wrist turn takes its own time.
    assert expert.movement_time(0.05, 0.0, 0.002) > expert.movement_time(0.05, 0.0, 0.02)
    assert expert.movement_time(0.0, np.pi / 2, 0.01) >= PEAK_SPEED_FACTOR * (np.pi / 2)


def test_resting_hand_streams_the_neutral_pose_with_tremor_only() -> None:
    runtime = _runtime(NOVICE)
    neutral = np.array(ControllerDevice.neutral_position)
    offsets = []
    for k in range(300):
        position, rotation, posture = runtime._sample(k / 30.0)
        offsets.append(position - neutral)
        assert np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9)
        assert np.allclose(posture, 0.0)
    offsets = np.array(offsets)
    rms = np.sqrt((offsets ** 2).mean(axis=0))
    assert np.all(rms > 0.2 * NOVICE.tremor.rms_m) and np.all(rms < 3 * NOVICE.tremor.rms_m)


def test_stream_rate_and_moves_need_an_engaged_clutch() -> None:
    with pytest.raises(SimOperatorError):
        OperatorRuntime(SessionClient("http://127.0.0.1:9", "s", "t"),
                        make_device("vr", np.random.default_rng(0)), EXPERT,
                        TrackingAlignment(np.eye(3), 1.0), np.random.default_rng(0), rate_hz=0.1)
    runtime = _runtime()

    async def move() -> None:
        await runtime.move_to(np.array([0.4, 0.0, 0.2]))

    with pytest.raises(SimOperatorError):
        asyncio.run(move())
    with pytest.raises(SimOperatorError):
        make_device("joystick", np.random.default_rng(0))



def test_a_hand_change_can_go_on_while_the_operator_does_something_else() -> None:
    now = [100.0]
    client = SessionClient("http://127.0.0.1:9", "s", "t")  # never connected
    rng = np.random.default_rng(0)
    runtime = OperatorRuntime(client, make_device("vr", rng), EXPERT,
                              TrackingAlignment(OPENXR_TO_ROBOT, 1.0), rng, clock=lambda: now[0])
    # Without a streaming loop nothing ticks: a waiting hand change could never return.
    asyncio.run(asyncio.wait_for(runtime.set_hand(1.0, wait=False), timeout=1.0))
    assert runtime.closure == pytest.approx(0.0)
    # The posture still moves over the skill's closing time, from where it was.
    now[0] += EXPERT.hand_close_s / 2
    assert 0.3 < runtime.closure < 0.7
    now[0] += EXPERT.hand_close_s / 2
    assert runtime.closure == pytest.approx(1.0)
