"""Task-policy checkpoints round-trip, and every refusal names the file and how to make one."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from policies.checkpoints import Checkpoint, load_checkpoint, save_checkpoint
from policies.errors import CheckpointError
from policies.task.checkpoint import (
    default_task_path,
    load_task_policy,
    registry_kind,
    save_task_policy,
)
from policies.task.features import InputSpec
from policies.task.model import TaskEnsemble
from policies.task.policy import TaskPolicy
from tests.policies.task.small import SMALL_NET
from tests.policies.task.tiny_data import N_ARM, N_HAND, observation_of, tiny_demonstrations

HINT = "tandem train policy --task pick_place --robot xarm7_ability --out"


def _ensemble(task: str = "pick_place", fixtures: tuple[str, ...] = ("box",)) -> TaskEnsemble:
    spec = InputSpec(N_ARM, N_HAND, "pose", fixtures)
    return TaskEnsemble(task, "xarm7_ability", spec, 3 + 3 * len(fixtures) + 3, SMALL_NET)


def test_a_saved_policy_loads_with_its_version(tmp_path: Path) -> None:
    path = tmp_path / "task.pt"
    version = save_task_policy(path, _ensemble(), {"note": "tiny"})
    ensemble, checkpoint = load_task_policy(path, "pick_place", "xarm7_ability")
    assert version == checkpoint.version and version.startswith("task-")
    assert checkpoint.metadata["note"] == "tiny" and ensemble.spec.fixtures == ("box",)
    assert default_task_path("pick_place").name == "task_pick_place.pt"
    assert registry_kind("pick_place") == "task_pick_place"


def test_missing_corrupt_and_foreign_files_say_how_to_train_one(tmp_path: Path) -> None:
    missing = tmp_path / "none.pt"
    with pytest.raises(CheckpointError, match=f"no pick_place task policy checkpoint at "
                                              f"{missing}.*{HINT}"):
        load_task_policy(missing, "pick_place", "xarm7_ability")
    corrupt = tmp_path / "corrupt.pt"
    corrupt.write_bytes(b"not a checkpoint")
    with pytest.raises(CheckpointError, match=f"(?s){corrupt} is not a readable.*{HINT}"):
        load_task_policy(corrupt, "pick_place", "xarm7_ability")
    other_kind = tmp_path / "switcher.pt"
    save_checkpoint(other_kind, Checkpoint("switcher", {}, {}))
    with pytest.raises(CheckpointError, match="'switcher' model.*tandem train policy"):
        load_task_policy(other_kind, "pick_place", "xarm7_ability")


def test_a_policy_of_another_task_or_robot_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "stack.pt"
    save_task_policy(path, _ensemble("stack"))
    with pytest.raises(CheckpointError, match=f"{path} holds a task policy for 'stack' on "
                                              f"'xarm7_ability'.*{HINT}"):
        load_task_policy(path, "pick_place", "xarm7_ability")
    save_task_policy(path, _ensemble())
    with pytest.raises(CheckpointError, match="not 'pick_place' on 'panda'.*--robot panda"):
        load_task_policy(path, "pick_place", "panda")


def test_inputs_that_do_not_fit_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "task.pt"
    save_task_policy(path, _ensemble())
    checkpoint = load_checkpoint(path, "task")
    inputs = dict(checkpoint.config["inputs"], n_arm=6)
    save_checkpoint(path, replace(checkpoint, config={**checkpoint.config, "inputs": inputs}))
    with pytest.raises(CheckpointError, match=f"{path} takes 6 arm and 6 hand joints.*{HINT}"):
        load_task_policy(path, "pick_place", "xarm7_ability")
    # Weights of a network with other inputs (a second fixture) under this config.
    save_checkpoint(path, replace(checkpoint, state_dict=_ensemble(
        fixtures=("box", "lid")).state_dict()))
    with pytest.raises(CheckpointError, match=f"{path}: its weights do not fit the network its "
                                              f"config describes \\(size mismatch for "
                                              f"vector_mean.*{HINT}"):
        load_task_policy(path, "pick_place", "xarm7_ability")


def test_a_scene_with_other_objects_is_refused_by_name(tmp_path: Path) -> None:
    path = tmp_path / "task.pt"
    save_task_policy(path, _ensemble(fixtures=("base_block",)))
    policy = TaskPolicy.load(path)
    frame = tiny_demonstrations(1)[0].frames[0]
    with pytest.raises(CheckpointError, match=f"{path} was trained on a scene with "
                                              f"\\['base_block'\\].*\\['box'\\]"):
        policy.check_observation(observation_of(frame))
    assert np.all(np.isfinite(TaskPolicy.load(
        _save(tmp_path, _ensemble())).act(observation_of(frame)).action))


def _save(tmp_path: Path, ensemble: TaskEnsemble) -> Path:
    path = tmp_path / "fits.pt"
    save_task_policy(path, ensemble)
    return path
