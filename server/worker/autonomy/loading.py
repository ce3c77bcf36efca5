"""The task policy an ``autonomy`` session runs, loaded at session start (and again, beside the
loop, when a new version is promoted: `server.worker.autonomy.reload`).

From the checkpoint the server resolved (`server.policies.PolicyResolver`: the promoted
``task_<task>`` version, else the shipped ``policies/checkpoints/task_<task>.pt``), with the
``kind@version`` label its steps record. Whatever goes wrong is a `PolicyUnavailable` whose
message names the file and the ``tandem train policy --task ...`` that makes one (the task
policy's own `CheckpointError`s say so), so the session fails to start with it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from server.worker.assist.loading import PolicyUnavailable

if TYPE_CHECKING:
    from policies.task.policy import TaskPolicy


TASK_POLICY_ROBOTS: tuple[str, ...] = ("xarm7_ability",)
"""Robots a task policy is trained for (arm and dexterous hand; `tandem train policy`)."""


def task_kind(task: str) -> str:
    """The policy kind of `task`'s task policy (the registry's and the shipped file's name)."""
    return f"task_{task}"


@dataclass(frozen=True)
class LoadedTaskPolicy:
    policy: TaskPolicy
    version: str
    threshold: float | None
    """The checkpoint's ``uncertainty_threshold`` metadata (None: it has none)."""


def load_task_policy(mode: str, task: str, robot: str, checkpoint: str | None = None,
                     label: str | None = None) -> LoadedTaskPolicy:
    """The `task` policy for `robot` at `checkpoint` (None: the shipped one)."""
    from policies.errors import CheckpointError
    from policies.task.checkpoint import default_task_path
    from policies.task.policy import TaskPolicy

    path = Path(checkpoint) if checkpoint else default_task_path(task)
    try:
        policy = TaskPolicy.load(path, task, robot)
        from policies.checkpoints import load_checkpoint

        metadata = load_checkpoint(path, "task").metadata
    except CheckpointError as exc:  # names the file and `tandem train policy --task ...`
        raise PolicyUnavailable(f"mode {mode!r}: {exc}") from exc
    threshold = metadata.get("uncertainty_threshold") if isinstance(metadata, dict) else None
    return LoadedTaskPolicy(policy, label or f"{task_kind(task)}@{policy.version}",
                            float(threshold) if isinstance(threshold, int | float) else None)
