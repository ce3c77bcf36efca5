"""The copilot's grasp trigger: the grasp site within a few cm of the object (inside counts),
once per approach."""

from __future__ import annotations

import numpy as np
import pytest

from server.worker.copilot.proximity import (
    GRASP_SITE_IN_PALM,
    NEAR_M,
    HandProximity,
    ObjectSurface,
    grasp_site,
)
from sim.objects.catalog import objects_in_split

IDENTITY = [1.0, 0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def box() -> ObjectSurface:
    spec = next(o for o in objects_in_split("train") if o.shape == "box")
    return ObjectSurface.of(spec)


def palm_with_site_at(point: np.ndarray) -> np.ndarray:
    """A palm pose (unturned) whose grasp site is at `point`."""
    return np.r_[np.asarray(point) - np.asarray(GRASP_SITE_IN_PALM), IDENTITY]


def test_the_site_is_in_the_palm_frame() -> None:
    turned = np.r_[[0.1, 0.2, 0.3], [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]]  # z 90°
    x, y, z = GRASP_SITE_IN_PALM
    np.testing.assert_allclose(grasp_site(turned), [0.1 - y, 0.2 + x, 0.3 + z], atol=1e-12)


def test_distance_is_zero_inside_and_grows_outside(box: ObjectSurface) -> None:
    assert box.distance(np.zeros(3)) == 0.0
    top = float(box.points[:, 2].max())
    assert box.distance(np.array([0.0, 0.0, top + 0.04])) == pytest.approx(0.04, abs=5e-3)


def test_it_fires_near_the_object_once_per_approach(box: ObjectSurface) -> None:
    proximity = HandProximity()
    proximity.begin(box)
    obj = np.r_[[0.5, 0.0, 0.03], IDENTITY]
    top = 0.03 + float(box.points[:, 2].max())
    far, near = np.array([0.5, 0.0, top + 0.1]), np.array([0.5, 0.0, top + NEAR_M / 2])
    assert not proximity.update(palm_with_site_at(far), obj)
    assert proximity.distance_m == pytest.approx(0.1, abs=5e-3)
    assert proximity.update(palm_with_site_at(near), obj)
    proximity.disarm()  # the grasp started
    assert not proximity.update(palm_with_site_at(near), obj)  # released next to it: no re-grip
    assert not proximity.update(palm_with_site_at(far), obj)  # moved away: re-armed
    assert proximity.armed and proximity.update(palm_with_site_at(near), obj)


def test_nothing_fires_before_an_episode_gave_it_an_object() -> None:
    assert not HandProximity().update(np.r_[[0.0, 0.0, 0.0], IDENTITY],
                                      np.r_[[0.0, 0.0, 0.0], IDENTITY])
