"""Which catalog objects each task can reset to, and the reset options that choose one.

Cheap to import (no simulator): the REST reset validates a chosen object here, before the
worker sees it, because a task env refuses an object outside its families by raising in its
reset, i.e. inside the worker's control loop. The families mirror the task envs'
``target_families`` (``sim/tasks/*.py``); ``tests/server/api/test_task_objects.py`` checks that
they agree, so a task that changes its families fails a test instead of a session.
"""

from __future__ import annotations

from typing import Any

from sim.objects.catalog import catalog

OBJECT_SPLITS: tuple[str, ...] = ("train", "held_out")

TASK_OBJECT_FAMILIES: dict[str, tuple[str, ...] | None] = {
    "pick_place": None,  # any family
    "stack": ("hex_prism",),
    "insertion": ("cylinder",),
}


class InvalidObjectChoice(ValueError):
    """An object or split the task cannot reset to; the message lists the valid choices."""


def task_objects(task: str, split: str | None = None) -> tuple[str, ...]:
    """Ids of the objects `task` can reset to (of `split` only, when given), in catalog order."""
    if task not in TASK_OBJECT_FAMILIES:
        raise InvalidObjectChoice(f"unknown task {task!r}; known: "
                                  f"{', '.join(TASK_OBJECT_FAMILIES)}")
    families = TASK_OBJECT_FAMILIES[task]
    return tuple(o.object_id for o in catalog()
                 if (families is None or o.shape in families)
                 and (split is None or o.split == split))


def object_reset_options(task: str, object_id: str | None = None,
                         object_split: str | None = None) -> dict[str, Any]:
    """The `Workcell.reset` options that choose `object_id` and/or `object_split` for `task`.

    An object names the episode's target exactly; a split makes the env draw the target from
    that split (seeded). Given both, the object must belong to the split: a "held-out"
    episode with a training object would mislabel an evaluation.
    """
    if object_split is not None and object_split not in OBJECT_SPLITS:
        raise InvalidObjectChoice(f"unknown object_split {object_split!r}; valid splits: "
                                  f"{', '.join(OBJECT_SPLITS)}")
    options: dict[str, Any] = {}
    if object_split is not None:
        options["object_split"] = object_split
    if object_id is not None:
        valid = task_objects(task, object_split)
        if object_id not in valid:
            where = f"{task}" + (f" ({object_split} split)" if object_split else "")
            raise InvalidObjectChoice(f"object {object_id!r} is not in the object set of "
                                      f"{where}; valid objects: {', '.join(valid)}")
        options["object_id"] = object_id
    return options
