"""Behaviour cloning of a task policy in seconds: on tiny reaches, and from a tiny storage read
back through the index and the object store."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from policies.errors import DatasetError
from policies.task.recorded import demonstration_from_recording, recorded_demonstrations
from policies.task.training import train_task_policy
from tests.policies.task.small import SMALL, SMALL_NET
from tests.policies.task.tiny_data import record_tiny_storage, tiny_demonstrations


def test_training_on_tiny_reaches_learns_their_direction() -> None:
    ensemble, report = train_task_policy(tiny_demonstrations(10), "pick_place", "xarm7_ability",
                                         replace(SMALL, epochs=40))
    assert report.n_train == 8 and report.n_held_out == 2 and report.object_input == "points"
    losses = report.epoch_losses
    assert set(losses) == {"loss", "l1", "l2", "direction", "closure", "aux_pose", "parts"}
    assert losses["loss"][-1] < 0.5 * losses["loss"][0]
    held = report.held_out
    assert held["closure_accuracy"] > 0.9 and held["arm_direction_cos"] > 0.5
    assert held["uncertainty_mean"] > 0.0 and len(ensemble.members) == 2


def test_the_plain_network_and_switched_off_terms_train_too() -> None:
    config = replace(SMALL, net=replace(SMALL_NET, enhance=False), object_input="pose",
                     losses=SMALL.losses.without("direction", "aux_pose"))
    ensemble, report = train_task_policy(tiny_demonstrations(4), "pick_place", "xarm7_ability",
                                         config)
    assert set(report.epoch_losses) == {"loss", "l1", "l2", "closure"}  # no part heads: no term
    assert report.object_input == "pose" and not ensemble.net.enhance


def test_nothing_to_train_on_is_a_dataset_error() -> None:
    with pytest.raises(DatasetError, match="no pick_place demonstrations"):
        train_task_policy([], "pick_place", "xarm7_ability", SMALL)


def test_successful_recordings_in_storage_train_a_policy(tmp_path: Path) -> None:
    from storage.db import Database
    from storage.objectstore import LocalObjectStore

    url, store_dir = record_tiny_storage(tmp_path, episodes=3,
                                         statuses=("succeeded", "failed"))
    database, store = Database.open(url), LocalObjectStore(store_dir)
    try:
        demos, data = recorded_demonstrations(database, store, "pick_place", "xarm7_ability")
        assert len(demos) == 3 and data["episodes"] == 3  # the failed ones are not examples
        assert recorded_demonstrations(database, store, "pick_place", "xarm7_ability",
                                       modes=("assist-neural",))[0] == []
        first, _ = recorded_demonstrations(database, store, "pick_place", "xarm7_ability",
                                           limit=2)
        assert [d.episode_id for d in first] == [d.episode_id for d in demos[:2]]
    finally:
        database.close()
    demo = demos[0]
    assert demo.source == "storage:teleop" and demo.frames[0].target == "cube"
    assert demo.frames[0].command is None and demo.frames[1].command is not None
    np.testing.assert_array_equal(demo.frames[1].command, demo.actions[0])
    _, report = train_task_policy(demos, "pick_place", "xarm7_ability", SMALL)
    assert report.n_train + report.n_held_out == 3 and report.train_steps > 0


def test_a_recording_of_another_task_or_robot_gives_nothing(tmp_path: Path) -> None:
    record_tiny_storage(tmp_path, episodes=1)
    path = next(tmp_path.glob("*.mcap"))
    assert demonstration_from_recording(path, "stack", "xarm7_ability") is None
    assert demonstration_from_recording(path, "pick_place", "panda") is None
