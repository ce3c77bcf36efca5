"""Which task policy a new autonomy session runs: the promoted ``task_<task>``
version, else the shipped ``task_<task>.pt``; a missing one, or one of another task or robot,
refuses the session naming the file and ``tandem train policy --task ...``."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from policies.checkpoints import default_checkpoint_path
from server.policies.resolver import PolicyResolver
from server.policies.versions import register_checkpoint
from server.worker.assist.loading import PolicyUnavailable
from storage.db import Database
from storage.objectstore import ObjectStore

ROBOT = "xarm7_ability"


def resolver(storage: tuple[Database, ObjectStore], tmp_path: Path, shipped: Path
             ) -> PolicyResolver:
    database, store = storage
    return PolicyResolver(database, store, tmp_path / "cache", shipped)


def test_autonomy_runs_the_shipped_task_policy_unless_one_is_registered(
        storage: tuple[Database, ObjectStore], tmp_path: Path, task_checkpoint: Path) -> None:
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(task_checkpoint, shipped / "task_pick_place.pt")
    policies = resolver(storage, tmp_path, shipped).for_mode("autonomy", robot=ROBOT,
                                                             task="pick_place")
    assert policies.task is not None
    assert policies.task.label.startswith("task_pick_place@shipped+")
    assert policies.task.path == shipped / "task_pick_place.pt"
    assert (policies.grasp, policies.switcher, policies.hand) == (None, None, None)
    database, store = storage
    register_checkpoint(database, store, "task_pick_place", task_checkpoint, promote=True)
    registered = resolver(storage, tmp_path, shipped).for_mode("autonomy", robot=ROBOT,
                                                               task="pick_place")
    assert registered.task is not None and registered.task.label == "task_pick_place@1"


def test_a_missing_task_policy_names_the_file_and_the_command(
        storage: tuple[Database, ObjectStore], tmp_path: Path) -> None:
    with pytest.raises(PolicyUnavailable) as error:
        resolver(storage, tmp_path, tmp_path).for_mode("autonomy", robot=ROBOT,
                                                       task="pick_place")
    message = str(error.value)
    assert str(tmp_path / "task_pick_place.pt") in message
    assert "`tandem train policy --task pick_place`" in message


def test_a_foreign_checkpoint_refuses_the_session(storage: tuple[Database, ObjectStore],
                                                  tmp_path: Path, task_checkpoint: Path
                                                  ) -> None:
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    # Another task's file under this task's name, and another kind's file.
    shutil.copy(task_checkpoint, shipped / "task_stack.pt")
    with pytest.raises(PolicyUnavailable) as error:
        resolver(storage, tmp_path, shipped).for_mode("autonomy", robot=ROBOT, task="stack")
    message = str(error.value)
    assert "'pick_place'" in message and "tandem train policy --task stack" in message
    shutil.copy(default_checkpoint_path("hand"), shipped / "task_pick_place.pt")
    with pytest.raises(PolicyUnavailable, match="tandem train policy --task pick_place"):
        resolver(storage, tmp_path, shipped).for_mode("autonomy", robot=ROBOT,
                                                      task="pick_place")
