"""Task-policy checkpoints: a `TaskEnsemble` with its config (task, robot, inputs), weights and
training provenance, through the shared `policies.checkpoints` format.

One file per task and robot; the shipped one for pick_place on the xArm7 + Ability hand is
``policies/checkpoints/task_pick_place.pt``. The file's model kind is ``task``; a registered
version's kind is ``task_<task>`` (`registry_kind`), so each task has its own lineage of
retraining rounds. Every refusal is a `CheckpointError` that names the file and the command
that makes the right one: a missing, unreadable or foreign file (the shared loader's checks),
one trained for another task or robot, and one whose inputs or outputs do not fit this robot
(`TaskPolicy.check_observation` adds the scene's objects).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from policies.checkpoints import CHECKPOINT_DIR, Checkpoint, load_checkpoint, load_weights
from policies.checkpoints import save_checkpoint as save_shared
from policies.errors import CheckpointError, PolicyError
from policies.task.model import TaskEnsemble
from sim.robots.specs import get_robot_spec

KIND = "task"


def default_task_path(task: str) -> Path:
    """The shipped checkpoint of `task` (``policies/checkpoints/task_<task>.pt``)."""
    return CHECKPOINT_DIR / f"task_{task}.pt"


def registry_kind(task: str) -> str:
    """The policy kind a trained `task` policy registers as (``task_<task>``)."""
    return f"{KIND}_{task}"


def train_command(task: str, robot: str, path: str | os.PathLike[str]) -> str:
    """The command that writes a `task` policy for `robot` to `path`."""
    return f"`tandem train policy --task {task} --robot {robot} --out {path}`"


def save_task_policy(path: str | os.PathLike[str], ensemble: TaskEnsemble,
                     metadata: dict[str, Any] | None = None) -> str:
    """Write `ensemble` to `path`; returns the checkpoint version string."""
    saved = save_shared(path, Checkpoint(KIND, ensemble.config(), ensemble.state_dict(),
                                         metadata or {}))
    return saved.version


def load_task_policy(path: str | os.PathLike[str] | None, task: str, robot: str
                     ) -> tuple[TaskEnsemble, Checkpoint]:
    """The `task` policy for `robot` at `path` (default: the shipped one), in eval mode."""
    path = Path(path) if path is not None else default_task_path(task)
    fix = train_command(task, robot, path)
    if not path.is_file():
        raise CheckpointError(f"no {task} task policy checkpoint at {path}; train one with {fix}")
    try:
        checkpoint = load_checkpoint(path, KIND)
    except CheckpointError as exc:
        # The shared loader's hint names `tandem train <kind>`; a task policy's command differs.
        message = str(exc).replace(f"`tandem train {KIND}`", fix)
        if fix not in message:
            message += f"; the {task} task policy is made with {fix}"
        raise CheckpointError(message) from exc
    config = checkpoint.config
    if (config.get("task"), config.get("robot")) != (task, robot):
        raise CheckpointError(
            f"{path} holds a task policy for {config.get('task')!r} on {config.get('robot')!r}, "
            f"not {task!r} on {robot!r}; train one with {fix}")
    try:
        ensemble = TaskEnsemble.from_config(config)
    except (KeyError, TypeError, ValueError, PolicyError) as exc:
        raise CheckpointError(f"{path}: task policy config is invalid ({exc}); re-create it with "
                              f"{fix}") from exc
    spec = get_robot_spec(robot)
    inputs = ensemble.spec
    if (inputs.n_arm, inputs.n_hand) != (len(spec.arm_joint_names), len(spec.hand_joint_names)):
        raise CheckpointError(
            f"{path} takes {inputs.n_arm} arm and {inputs.n_hand} hand joints; {robot} has "
            f"{len(spec.arm_joint_names)} and {len(spec.hand_joint_names)}; train one with {fix}")
    try:
        load_weights(ensemble, checkpoint, str(path))
    except CheckpointError as exc:
        first = next((line.strip() for line in str(exc).splitlines() if "mismatch" in line
                      or "Missing" in line or "Unexpected" in line), "")
        raise CheckpointError(f"{path}: its weights do not fit the network its config describes "
                              f"({first.rstrip('.')}); re-create it with {fix}") from exc
    ensemble.eval()
    return ensemble, checkpoint
