"""Behaviour cloning of the hand policy on a tiny dataset, in seconds; checkpoints round-trip and
refuse what they cannot run."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from policies.checkpoints import Checkpoint, save_checkpoint
from policies.errors import CheckpointError, DatasetError
from policies.hand.checkpoint import load_hand_policy, save_hand_policy
from policies.hand.dataset import HandDataset, merge
from policies.hand.interface import HandPhase
from policies.hand.learned import LearnedHandPolicy
from policies.hand.model import HandGRU
from policies.hand.pipeline import train_and_save
from policies.hand.training import HandTrainConfig, train_hand_policy
from tests.policies.hand.sensing import reading
from tests.policies.hand.tiny_data import tiny_dataset

FAST = HandTrainConfig(epochs=40, batch_size=4, hidden=16)


def test_training_on_a_tiny_dataset_learns_the_closing_law() -> None:
    dataset = tiny_dataset()
    model, report = train_hand_policy(dataset, FAST)
    assert report.n_train + report.n_held_out == len(dataset.sequences)
    assert report.n_held_out >= 2 and set(report.held_out_rms) >= {"all", "operator"}
    assert report.epoch_losses[-1] < 0.5 * report.epoch_losses[0]
    _, held_out = dataset.split()
    spread = float(np.concatenate([s.deltas for s in held_out]).std())
    assert report.held_out_rms["all"] < 0.5 * spread  # far better than a constant guess


def test_the_split_is_by_episode_and_keeps_both_sources_in_both_parts() -> None:
    train, held_out = tiny_dataset(20).split()
    assert {s.source for s in train} == {s.source for s in held_out} == {
        "force-controller", "operator"}
    assert not {s.episode_id for s in train} & {s.episode_id for s in held_out}


def test_a_dataset_round_trips_through_its_file(tmp_path: Path) -> None:
    dataset = tiny_dataset(4)
    dataset.save(tmp_path / "hand.npz")
    loaded = HandDataset.load(tmp_path / "hand.npz")
    assert loaded.summary() == dataset.summary() and loaded.metadata == dataset.metadata
    np.testing.assert_array_equal(loaded.sequences[2].deltas, dataset.sequences[2].deltas)
    with pytest.raises(DatasetError, match="no hand dataset"):
        HandDataset.load(tmp_path / "missing.npz")


def test_too_little_data_is_a_dataset_error() -> None:
    with pytest.raises(DatasetError):
        train_hand_policy(HandDataset(tiny_dataset(1).sequences), FAST)


def test_the_trained_policy_saves_loads_and_closes_the_hand(tmp_path: Path) -> None:
    path = tmp_path / "hand.pt"
    result = train_and_save([merge([tiny_dataset(12)])], FAST, path)
    assert Path(result.path) == path and result.version.startswith("hand-")
    policy = LearnedHandPolicy.load(path)
    assert policy.version == result.version
    open_hand = np.array([-1.8, 0.3, 0.3, 0.3, 0.3, 0.0])
    policy.reset(open_hand)
    np.testing.assert_allclose(policy.step(reading(open_hand)).targets, open_hand)
    policy.grasp()
    command = policy.step(reading(open_hand, qd=np.ones(6)))
    assert command.phase is HandPhase.CLOSING
    assert np.all(command.targets[1:5] > open_hand[1:5])  # free fingers close (q1 joints)


def test_a_missing_checkpoint_names_the_file_and_how_to_make_it(tmp_path: Path) -> None:
    missing = tmp_path / "nowhere" / "hand.pt"
    with pytest.raises(CheckpointError, match="tandem train hand") as info:
        LearnedHandPolicy.load(missing)
    assert str(missing) in str(info.value)


def test_a_checkpoint_for_another_robot_is_refused_with_the_file_and_the_fix(
        tmp_path: Path) -> None:
    path = tmp_path / "hand_panda.pt"
    save_hand_policy(path, HandGRU(21, 6, 8, robot="panda"))
    with pytest.raises(CheckpointError) as info:
        load_hand_policy(path, "xarm7_ability")
    message = str(info.value)
    assert str(path) in message and "'panda'" in message and "tandem train hand" in message


def test_a_checkpoint_of_another_kind_or_shape_is_refused(tmp_path: Path) -> None:
    other = tmp_path / "switcher.pt"
    save_checkpoint(other, Checkpoint("switcher", {}, {"w": torch.zeros(1)}))
    with pytest.raises(CheckpointError, match="switcher"):
        load_hand_policy(other)
    wrong = tmp_path / "wrong.pt"
    model = HandGRU(21, 6, 8)
    save_checkpoint(wrong, Checkpoint("hand", {**model.config(), "hidden": 9},
                                      model.state_dict()))
    with pytest.raises(CheckpointError, match="does not fit"):
        load_hand_policy(wrong)
