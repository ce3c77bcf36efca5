"""A small real task policy for the autonomy tests: `policies.task`'s own training API on a
few scripted pick_place demonstrations, a few epochs (seconds on 2 cores). Not a good policy,
and not meant to be: the tests drive the situations the detectors watch for; they need the
real `TaskPolicy` (its act, its ensemble's disagreement, its validate) behind the mode."""

from __future__ import annotations

from pathlib import Path

from policies.task.model import NetConfig
from policies.task.pipeline import sim_demonstrations, train_and_save
from policies.task.training import TaskTrainConfig

TASK, ROBOT = "pick_place", "xarm7_ability"


def train_tiny_task_policy(out: Path) -> Path:
    # Three successful demonstrations, whichever seeds give them on this machine's physics.
    demos, data = sim_demonstrations(TASK, ROBOT, 30, wanted=3)
    config = TaskTrainConfig(epochs=3, object_input="pose",
                             net=NetConfig(widths=(32,), head_width=16, part_width=8, members=3))
    return Path(train_and_save(demos, data, TASK, ROBOT, config, out).path)
