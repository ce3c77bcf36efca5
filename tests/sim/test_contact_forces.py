"""Fingertip contact forces: the sum of contact impulses over the physics step, per fingertip;
glitches come back as invalid readings, never as exceptions."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pytest

from sim.contact_forces import MAX_PLAUSIBLE_FORCE_N, net_fingertip_forces
from sim.hand_sensing import HandSensor, drive_efforts
from sim.robots.fingertips import fingertips
from sim.scripted import ScriptedController


@dataclass
class _Point:
    impulse: np.ndarray


@dataclass
class _Body:
    entity: object


@dataclass
class _Contact:
    bodies: list[_Body]
    points: list[_Point] = field(default_factory=list)


TIP_A, TIP_B, OBJECT, TABLE = object(), object(), object(), object()
LINKS = ("a_tip", "b_tip")


def _contact(first: object, second: object, *impulses: list[float]) -> _Contact:
    return _Contact([_Body(first), _Body(second)],
                    [_Point(np.array(i, dtype=np.float64)) for i in impulses])


def test_impulses_are_summed_signed_by_side_and_divided_by_the_timestep() -> None:
    contacts = [
        _contact(TIP_A, OBJECT, [0.01, 0.0, 0.0], [0.01, 0.0, 0.0]),  # on A: +0.02 N s along x
        _contact(OBJECT, TIP_B, [0.0, 0.03, 0.0]),  # on the object; B gets the opposite
        _contact(OBJECT, TABLE, [5.0, 5.0, 5.0]),  # no fingertip: ignored
    ]
    forces = net_fingertip_forces(contacts, [TIP_A, TIP_B], LINKS, timestep=0.01)
    assert forces.valid and forces.reason is None
    np.testing.assert_allclose(forces.vectors, [[2.0, 0.0, 0.0], [0.0, -3.0, 0.0]])
    np.testing.assert_allclose(forces.magnitudes, [2.0, 3.0])


def test_no_contact_is_zero_force() -> None:
    forces = net_fingertip_forces([], [TIP_A, TIP_B], LINKS, timestep=0.01)
    assert forces.valid
    np.testing.assert_array_equal(forces.magnitudes, [0.0, 0.0])


@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_a_non_finite_impulse_is_an_invalid_reading_naming_the_fingertip(bad: float) -> None:
    forces = net_fingertip_forces([_contact(OBJECT, TIP_B, [bad, 0.0, 0.0])], [TIP_A, TIP_B],
                                  LINKS, timestep=0.01)
    assert not forces.valid
    assert "non-finite" in (forces.reason or "") and "b_tip" in (forces.reason or "")
    np.testing.assert_array_equal(forces.vectors, np.zeros((2, 3)))


def test_a_force_above_the_plausible_limit_is_invalid() -> None:
    impulse = (MAX_PLAUSIBLE_FORCE_N + 1.0) * 0.01
    forces = net_fingertip_forces([_contact(TIP_A, OBJECT, [impulse, 0.0, 0.0])],
                                  [TIP_A, TIP_B], LINKS, timestep=0.01)
    assert not forces.valid
    assert "a_tip" in (forces.reason or "") and "limit" in (forces.reason or "")
    # Just below the limit is a force.
    ok = net_fingertip_forces([_contact(TIP_A, OBJECT, [impulse * 0.99, 0.0, 0.0])],
                              [TIP_A, TIP_B], LINKS, timestep=0.01)
    assert ok.valid


def test_a_bad_timestep_is_invalid_not_a_division_error() -> None:
    assert not net_fingertip_forces([], [TIP_A], LINKS[:1], timestep=0.0).valid


def test_drive_efforts_follow_the_pd_law_and_saturate() -> None:
    effort = drive_efforts(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]),
                           np.array([0.001, 0.0, 0.0]), np.full(3, 1000.0), np.full(3, 100.0),
                           np.full(3, 6.0))
    np.testing.assert_allclose(effort, [1.0, -6.0, -6.0])


def test_free_air_gives_no_fingertip_force(workcell) -> None:
    cell = workcell("pick_place")
    obs = cell.reset(0)
    sensor = HandSensor(cell.env, cell.robot)
    for _ in range(10):
        obs = cell.step(cell.spec.rest_action)
    sensing = sensor.read()
    assert sensing.valid and sensing.reason is None
    assert sensing.q.shape == (len(cell.spec.hand_joint_names),)
    assert sensing.effort.shape == (len(cell.spec.hand_joint_names)
                                    + len(cell.spec.coupled_joints),)
    np.testing.assert_allclose(sensing.tip_forces, 0.0, atol=1e-6)
    np.testing.assert_allclose(sensing.q, obs.hand_q)


def test_an_object_squeezed_by_the_closed_hand_pushes_back_on_the_touching_fingertips(
        workcell) -> None:
    cell = workcell("pick_place")
    obs = cell.reset(1)  # the scripted grasp lifts this seed's object
    controller = ScriptedController(cell)
    while controller.phase != "carry":
        obs = cell.step(controller.act(obs))
    sensing = HandSensor(cell.env, cell.robot).read()
    assert sensing.valid
    hand = fingertips(cell.robot)
    env = cell.env
    target = env.target._objs[0]  # an actor wraps the entity itself (a link wraps a body)
    tips = {env.agent.robot.links_map[name]._objs[0].entity: i
            for i, name in enumerate(hand.tip_links)}
    touching = set()
    for contact in env.scene.px.get_contacts():
        a, b = (body.entity for body in contact.bodies)
        for tip, other in ((a, b), (b, a)):
            if tip in tips and other is target and any(
                    np.linalg.norm(p.impulse) > 0 for p in contact.points):
                touching.add(tips[tip])
    assert len(touching) >= 2, "the scripted grasp holds the object between fingertips"
    for i in touching:
        assert sensing.tip_forces[i] > 1.0, (hand.tip_links[i], sensing.tip_forces)
    assert np.all(sensing.tip_forces < MAX_PLAUSIBLE_FORCE_N)
    assert np.all(np.abs(sensing.effort) <= 6.0 + 1e-9)  # the hand drives' force limit
