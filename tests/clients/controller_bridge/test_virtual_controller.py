"""Integrating motion into a controller pose, and the automatic clutch."""

from __future__ import annotations

import math

import numpy as np
import pytest

from clients.controller_bridge.commands import ControlFrame
from clients.controller_bridge.virtual_controller import ClutchTiming, VirtualController
from protocol.rotations import quaternion_to_matrix

DT = 1 / 30


def test_first_motion_engages_without_moving_then_rates_integrate() -> None:
    controller = VirtualController(timing=ClutchTiming(linger_s=0.2))
    forward = ControlFrame(linear=(0.3, 0.0, 0.0))
    first = controller.update(forward, DT, now=0.0)
    # The server anchors the stroke at the first engaged sample: nothing to integrate before.
    assert first.clutch_engaged and first.position == (0.0, 0.0, 0.0)
    t = 0.0
    for _ in range(30):
        t += DT
        sample = controller.update(forward, DT, now=t)
    assert sample.position[0] == pytest.approx(0.3, rel=1e-6)
    assert sample.clutch_engaged


def test_clutch_lingers_then_releases_and_the_next_stroke_re_anchors() -> None:
    controller = VirtualController(timing=ClutchTiming(linger_s=0.2))
    controller.update(ControlFrame(step_linear=(0.01, 0, 0)), DT, now=0.0)
    controller.update(ControlFrame(step_linear=(0.01, 0, 0)), DT, now=0.05)
    assert controller.update(ControlFrame(), DT, now=0.2).clutch_engaged  # still lingering
    released = controller.update(ControlFrame(), DT, now=0.3)
    assert not released.clutch_engaged and released.position[0] == pytest.approx(0.01)
    restroke = controller.update(ControlFrame(step_linear=(0.01, 0, 0)), DT, now=0.4)
    assert restroke.clutch_engaged and restroke.position[0] == pytest.approx(0.01)


def test_explicit_clutch_overrides_the_automatic_one() -> None:
    controller = VirtualController()
    held = controller.update(ControlFrame(clutch=True), DT, now=0.0)
    assert held.clutch_engaged
    moved = controller.update(ControlFrame(clutch=True, step_linear=(0, 0, 0.05)), DT, now=5.0)
    assert moved.clutch_engaged and moved.position[2] == pytest.approx(0.05)
    assert not controller.update(ControlFrame(clutch=False, linear=(1, 0, 0)), DT,
                                 now=5.1).clutch_engaged


def test_angular_rates_rotate_about_base_axes() -> None:
    controller = VirtualController()
    yaw = ControlFrame(angular=(0.0, 0.0, math.pi / 2))
    controller.update(yaw, DT, now=0.0)
    t = 0.0
    for _ in range(30):  # one second at pi/2 rad/s
        t += DT
        sample = controller.update(yaw, DT, now=t)
    rotation = quaternion_to_matrix(np.asarray(sample.quaternion))
    np.testing.assert_allclose(rotation @ [1, 0, 0], [0, 1, 0], atol=1e-9)


def test_trigger_holds_absolute_values_and_clamps_steps() -> None:
    controller = VirtualController()
    assert controller.update(ControlFrame(trigger=0.7), DT, now=0).trigger == pytest.approx(0.7)
    assert controller.update(ControlFrame(trigger_step=0.5), DT, now=0.1).trigger == 1.0
    assert controller.update(ControlFrame(trigger_step=-2), DT, now=0.2).trigger == 0.0
