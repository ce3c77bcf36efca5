"""Which hand policy a new copilot session runs: the promoted hand version, else the
shipped file; none for the force controller; a missing shipped file, or a registered version
trained for another robot, refuses the session naming the file and how to make it."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from policies.checkpoints import default_checkpoint_path
from policies.hand.checkpoint import save_hand_policy
from policies.hand.model import HandGRU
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


def test_copilot_runs_the_shipped_hand_policy_unless_one_is_registered(storage, tmp_path
                                                                       ) -> None:
    shipped = tmp_path / "shipped"
    shipped.mkdir()
    shutil.copy(default_checkpoint_path("hand"), shipped / "hand.pt")
    policies = resolver(storage, tmp_path, shipped).for_mode("copilot", robot=ROBOT)
    assert policies.hand is not None and policies.hand.label.startswith("hand@shipped+")
    assert policies.hand.path == shipped / "hand.pt"
    assert (policies.grasp, policies.switcher) == (None, None)
    database, store = storage
    register_checkpoint(database, store, "hand", default_checkpoint_path("hand"), promote=True)
    registered = resolver(storage, tmp_path, shipped).for_mode("copilot", robot=ROBOT)
    assert registered.hand is not None and registered.hand.label == "hand@1"


def test_the_force_controller_needs_no_checkpoint(storage, tmp_path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    policies = resolver(storage, tmp_path, empty).for_mode(
        "copilot", robot=ROBOT, hand_policy="force-controller")
    assert policies.hand is None


def test_a_missing_hand_checkpoint_names_the_file_and_the_command(storage, tmp_path) -> None:
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(PolicyUnavailable) as error:
        resolver(storage, tmp_path, empty).for_mode("copilot", robot=ROBOT)
    message = str(error.value)
    assert str(empty / "hand.pt") in message and "`tandem train hand`" in message


def test_a_registered_hand_policy_for_another_robot_refuses_the_session(storage, tmp_path
                                                                         ) -> None:
    database, store = storage
    other = tmp_path / "other.pt"
    save_hand_policy(other, HandGRU(input_dim=4, output_dim=2, hidden=4, robot="some_robot"))
    register_checkpoint(database, store, "hand", other, promote=True)
    with pytest.raises(PolicyUnavailable) as error:
        resolver(storage, tmp_path, tmp_path).for_mode("copilot", robot=ROBOT)
    message = str(error.value)
    assert "hand@1" in message and "'some_robot'" in message
    assert f"`tandem train hand --robot {ROBOT}" in message
