"""A dataset version read back as task-policy demonstrations: one per run of included steps,
classed by source and window, with the DAgger label on the human's steps only; a recording
changed since the freeze is refused. And the loss term on that label."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from policies.errors import DatasetError
from policies.task.losses import Targets, dagger_term
from policies.task.model import MemberOutput
from policies.task.versioned import version_demonstrations
from policies.task.weighting import StepClass
from storage.dataset_versions import DatasetSpec, freeze_dataset
from storage.db import Database
from storage.objectstore import open_object_store
from tests.storage.autonomy_recordings import Plan, Storage

FAILED = Plan(status="failed", runs=((2, "hold"), (20, "policy"), (12, "correction"),
                                     (3, "hold"), (10, "policy")))


def _version(storage: Storage) -> dict:
    database = Database.open(storage.url)
    try:
        dataset = freeze_dataset(database, open_object_store(storage.store_url),
                                 DatasetSpec(task="pick_place", robot="xarm7_ability")).dataset
        return dict(dataset.manifest or {})
    finally:
        database.close()


def test_a_version_reads_as_classed_demonstrations_with_labels(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    success, failure = storage.record(Plan(), FAILED)
    demos, data = version_demonstrations(open_object_store(storage.store_url),
                                         _version(storage))
    by_group: dict[str | None, list] = {}
    for demo in demos:
        by_group.setdefault(demo.split_group, []).append(demo)
    assert set(by_group) == {success, failure} and data["segments"] == 2
    whole, = by_group[success]
    part, = by_group[failure]
    assert whole.n_steps == 42 and part.n_steps == 17  # holds out; window + correction
    assert whole.classes is not None and part.classes is not None
    assert list(np.bincount(whole.classes, minlength=4)) == [0, 25, 12, 5]
    assert list(part.classes) == [StepClass.PRE_INTERVENTION] * 5 + [StepClass.INTERVENTION] * 12
    assert part.proposals is not None
    human = part.classes == StepClass.INTERVENTION
    assert np.all(np.isfinite(part.proposals[human]))  # the DAgger label, where the human drove
    assert np.all(np.isnan(part.proposals[~human]))
    assert data["steps_by_class"] == {"robot": 25, "intervention": 24, "pre_intervention": 10}


def test_the_task_policys_own_hand_overs_are_left_out_and_cut_the_runs(tmp_path: Path) -> None:
    """The grasp policy's steps under the task policy's authority (grasping for it, then
    holding its grip while it carries) teach the task policy nothing: its approach ends where
    it handed over, and what follows the release is a run of its own."""
    storage = Storage(tmp_path)
    episode, = storage.record(Plan(runs=((2, "hold"), (10, "policy"), (6, "handed_over"),
                                         (8, "carry"), (4, "policy"))))
    demos, data = version_demonstrations(open_object_store(storage.store_url), _version(storage))
    assert [(d.episode_id, d.n_steps) for d in demos] == [(f"{episode}@2", 10),
                                                          (f"{episode}@26", 4)]
    assert {d.split_group for d in demos} == {episode}
    assert data["steps"] == 14 and data["steps_by_class"] == {"robot": 14}


def test_a_recording_changed_since_the_freeze_is_refused(tmp_path: Path) -> None:
    storage = Storage(tmp_path)
    episode, = storage.record(FAILED)
    manifest = _version(storage)
    key = manifest["episodes"][0]["recording_key"]
    store = open_object_store(storage.store_url)
    store.put_bytes(key, store.get(key) + b"\0")
    with pytest.raises(DatasetError, match=f"episode {episode}.*changed since the dataset"):
        version_demonstrations(store, manifest)


def test_the_dagger_term_asks_only_to_beat_the_old_proposal_where_there_is_one() -> None:
    human = torch.zeros(3, 2, 4)
    prediction = torch.full((3, 2, 4), 0.5)
    proposal = torch.tensor([[1.0] * 4, [0.2] * 4, [1.0] * 4])  # worse, better, worse
    targets = Targets(human, torch.zeros(3, 2, 3), torch.zeros(3), torch.zeros(3, 1),
                      proposal=proposal, has_proposal=torch.tensor([1.0, 1.0, 0.0]))
    output = MemberOutput(prediction, torch.zeros(3), torch.zeros(3, 1))
    # prediction 0.5 from the human; the first proposal was 1.0 away (nothing to ask), the
    # second 0.2 (0.3 to make up), the third has no proposal
    assert torch.allclose(dagger_term(output, targets), torch.tensor([0.0, 0.3, 0.0]))
    assert torch.equal(dagger_term(output, Targets(human, torch.zeros(3, 2, 3), torch.zeros(3),
                                                   torch.zeros(3, 1))), torch.zeros(3))
