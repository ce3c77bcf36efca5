"""Task and robot names."""

from __future__ import annotations

import pytest

from sim.errors import UnknownTaskError
from sim.registry import env_id, list_robots, list_tasks


def test_every_task_has_an_env_id_and_both_robots_are_listed() -> None:
    assert set(list_tasks()) == {"pick_place", "stack", "insertion"}
    assert len({env_id(t) for t in list_tasks()}) == 3
    assert list_robots() == ("xarm7_ability", "panda")


def test_unknown_task_names_the_known_ones() -> None:
    with pytest.raises(UnknownTaskError, match="pick_place"):
        env_id("juggle")


def test_registered_with_maniskill() -> None:
    from mani_skill.utils.registration import REGISTERED_ENVS

    from sim.registry import register_all

    register_all()
    assert all(env_id(t) in REGISTERED_ENVS for t in list_tasks())
