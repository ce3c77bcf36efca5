"""The parametric force controller: eq. 1 per finger inside the shared grasp phases."""

from __future__ import annotations

import numpy as np
import pytest

from policies.errors import PolicyConfigError, PolicyInputError
from policies.hand.force_controller import ForceController, ForceControllerConfig
from policies.hand.interface import HandPhase
from policies.hand.phases import PhaseConfig
from sim.errors import SimError
from tests.policies.hand.sensing import HAND, reading

OPEN = np.array([-1.8, 0.3, 0.3, 0.3, 0.3, 0.0])  # thumb opposed, fingers preshaped
CLOSING = list(HAND.closing_indices)  # thumb_q2, index..pinky q1


def _controller(**kwargs: float) -> ForceController:
    return ForceController(config=ForceControllerConfig(**kwargs))  # type: ignore[arg-type]


def test_the_increment_is_c_in_free_air_and_decays_with_force() -> None:
    ctl = _controller(c=0.1, k=0.5, thumb_scale=0.5)
    free = ctl.increments(np.zeros(5))
    np.testing.assert_allclose(free, [0.05, 0.1, 0.1, 0.1, 0.1])  # thumb first, at half rate
    pressed = ctl.increments(np.array([0.0, 2.0, 4.0, 8.0, 0.0]))
    np.testing.assert_allclose(pressed[1:4], 0.1 * np.exp(-0.5 * np.array([2.0, 4.0, 8.0])))
    assert np.all(np.diff(pressed[1:4]) < 0)
    np.testing.assert_allclose(ctl.increments(np.array([-3.0] * 5)), free)  # no negative force


def test_open_until_the_trigger_then_each_finger_is_pushed_past_where_it_is() -> None:
    ctl = _controller(c=0.1, k=0.5, thumb_scale=1.0)
    ctl.reset(OPEN)
    command = ctl.step(reading(OPEN))
    assert command.phase is HandPhase.OPEN and command.reason is None
    np.testing.assert_allclose(command.targets, OPEN)
    ctl.grasp()
    q = OPEN + np.array([0.0, 0.2, 0.1, 0.0, 0.0, 0.05])
    forces = np.array([0.0, 3.0, 0.0, 0.0, 1.0])
    command = ctl.step(reading(q, forces, qd=np.full(6, 1.0)))
    assert command.phase is HandPhase.CLOSING
    expected = q[CLOSING] + 0.1 * np.exp(-0.5 * forces)
    np.testing.assert_allclose(command.targets[CLOSING], expected)
    assert command.targets[0] == OPEN[0]  # the thumb rotator keeps its trigger target
    assert command.grip_force == pytest.approx(4.0)


def test_settled_fingers_hold_and_the_release_opens() -> None:
    phases = PhaseConfig(settle_steps=2, max_closing_steps=50, release_steps=3)
    ctl = ForceController(config=ForceControllerConfig(phases=phases))
    ctl.reset(OPEN)
    ctl.grasp()
    assert ctl.step(reading(OPEN, qd=np.ones(6))).phase is HandPhase.CLOSING
    ctl.step(reading(OPEN, np.full(5, 10.0)))
    assert ctl.step(reading(OPEN, np.full(5, 10.0))).phase is HandPhase.HOLDING
    ctl.grasp()  # already gripping: no effect
    assert ctl.phase is HandPhase.HOLDING
    ctl.release()
    phases_seen = [ctl.step(reading(OPEN + 0.5)).phase for _ in range(3)]
    assert phases_seen == [HandPhase.RELEASING, HandPhase.RELEASING, HandPhase.OPEN]
    np.testing.assert_allclose(ctl.step(reading(OPEN + 0.5)).targets, OPEN)


def test_a_finger_that_never_settles_still_turns_to_holding() -> None:
    ctl = ForceController(config=ForceControllerConfig(phases=PhaseConfig(max_closing_steps=5)))
    ctl.reset(OPEN)
    ctl.grasp()
    curling = [OPEN + np.r_[0.0, 0.05 * i, 0.0, 0.0, 0.0, 0.0] for i in range(6)]
    phases = [ctl.step(reading(q, np.full(5, 10.0))).phase for q in curling]
    assert phases[3] is HandPhase.CLOSING and phases[4] is HandPhase.HOLDING


def _closing_steps(readings: list) -> int | None:
    """Steps from the trigger until HOLDING (None: not within `readings`)."""
    ctl = ForceController(config=ForceControllerConfig(phases=PhaseConfig(settle_steps=4)))
    ctl.reset(OPEN)
    ctl.grasp()
    for n, sensing in enumerate(readings, start=1):
        if ctl.step(sensing).phase is HandPhase.HOLDING:
            return n
    return None


def test_fingertips_chattering_on_the_object_have_set_their_grip() -> None:
    # Pressed on an object, a fingertip's velocity jumps +-1 rad/s from step to step while its
    # angle stays within a hundredth of a radian: the grip has set.
    rng = np.random.default_rng(0)
    chatter = [reading(OPEN + rng.uniform(-0.005, 0.005, 6), np.full(5, 20.0),
                       qd=rng.choice([-1.0, 1.0], 6)) for _ in range(10)]
    assert _closing_steps(chatter) == 5  # the first full window


def test_the_thumb_and_a_finger_on_the_object_set_the_grip_while_the_others_curl() -> None:
    def step(i: int, touching: tuple[int, ...]) -> object:
        q = OPEN.copy()
        q[[1, 2, 3, 4]] += 0.06 * i  # every finger curls ...
        forces = np.zeros(5)
        for finger in touching:  # ... but those on the object stop there
            q[CLOSING[finger]] = OPEN[CLOSING[finger]] + 0.2
            forces[finger] = 15.0
        return reading(q, forces)

    assert _closing_steps([step(i, (0, 2)) for i in range(10)]) == 5  # thumb and middle
    # Fingers on the object without the thumb: nothing opposes them yet.
    assert _closing_steps([step(i, (1, 2, 3)) for i in range(10)]) is None


def test_unusable_sensing_holds_the_last_command_and_says_why() -> None:
    ctl = _controller()
    ctl.reset(OPEN)
    ctl.grasp()
    last = ctl.step(reading(OPEN, qd=np.ones(6)))
    glitch = reading(OPEN + 1.0, valid=False, reason="non-finite contact force on index_L2")
    held = ctl.step(glitch)
    np.testing.assert_array_equal(held.targets, last.targets)
    assert held.phase is HandPhase.CLOSING
    assert held.reason is not None and "index_L2" in held.reason
    assert ctl.step(reading(OPEN, qd=np.ones(6))).reason is None  # and carries on after it


def test_targets_stay_within_the_joint_limits() -> None:
    ctl = _controller(c=0.5)
    ctl.reset(OPEN)
    ctl.grasp()
    command = ctl.step(reading(np.array([-1.8, 2.09, 2.09, 2.09, 2.09, 2.09])))
    assert np.all(command.targets <= 2.0943951 + 1e-9)


@pytest.mark.parametrize("kwargs", [{"c": 0.0}, {"c": -1.0}, {"k": -0.1}, {"c": np.nan},
                                    {"thumb_scale": 1.5}])
def test_constants_out_of_range_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(PolicyConfigError):
        ForceControllerConfig(**kwargs)  # type: ignore[arg-type]


def test_a_bad_open_posture_and_a_hand_without_fingertips_are_refused() -> None:
    with pytest.raises(PolicyInputError):
        _controller().reset(np.array([0.0, np.nan, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(SimError, match="panda"):
        ForceController("panda")
