"""`server.task_objects`: the object sets the REST reset accepts agree with the task envs."""

from __future__ import annotations

import pytest

from server.catalog import TASKS
from server.task_objects import (
    TASK_OBJECT_FAMILIES,
    InvalidObjectChoice,
    object_reset_options,
    task_objects,
)
from sim.objects.catalog import catalog, get_object


def test_the_families_are_the_task_envs_own() -> None:
    import sim.tasks  # noqa: F401  (registers the envs; imports ManiSkill)
    from sim.tasks.base import TandemTaskEnv

    envs = {env.task_name: env.target_families for env in TandemTaskEnv.__subclasses__()}
    assert envs == TASK_OBJECT_FAMILIES and set(TASK_OBJECT_FAMILIES) == set(TASKS)


def test_each_task_offers_objects_of_its_families_in_both_splits() -> None:
    assert task_objects("pick_place") == tuple(o.object_id for o in catalog())
    for task in ("stack", "insertion"):
        families = TASK_OBJECT_FAMILIES[task]
        assert families is not None
        for split in ("train", "held_out"):
            chosen = task_objects(task, split)
            assert chosen, (task, split)
            assert all(get_object(i).shape in families and get_object(i).split == split
                       for i in chosen)


def test_reset_options_name_what_was_chosen() -> None:
    assert object_reset_options("stack") == {}
    assert object_reset_options("insertion", "cylinder_01") == {"object_id": "cylinder_01"}
    assert object_reset_options("pick_place", object_split="held_out") == {
        "object_split": "held_out"}


@pytest.mark.parametrize(("args", "needle"), [
    (("stack", "teapot"), "valid objects: hex_prism_00, hex_prism_01"),
    (("insertion", "hex_prism_00"), "not in the object set of insertion; valid objects: cyl"),
    (("insertion", "cylinder_00", "held_out"), "(held_out split); valid objects: cylinder_03"),
    (("stack", None, "test"), "valid splits: train, held_out"),
    (("juggle", "box_00"), "unknown task 'juggle'"),
])
def test_bad_choices_say_what_is_valid(args: tuple, needle: str) -> None:
    with pytest.raises(InvalidObjectChoice) as raised:
        object_reset_options(*args)
    assert needle in str(raised.value)
