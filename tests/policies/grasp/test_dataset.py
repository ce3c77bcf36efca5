import numpy as np
import pytest

from policies.errors import DatasetError
from policies.grasp.dataset import GraspDataset, concatenate


def _dataset(lifted: list[bool] | None) -> GraspDataset:
    n = 3
    return GraspDataset(
        np.zeros((n, 4, 3), np.float32), np.tile(np.eye(4), (n, 1, 1)), np.zeros((n, 6)),
        np.array(["a", "b", "c"]), {"k": 1}, None if lifted is None else np.array(lifted),
    )


def test_lift_outcomes_survive_save_subset_and_concatenate(tmp_path) -> None:
    data = _dataset([True, False, True])
    data.save(tmp_path / "d.npz")
    back = GraspDataset.load(tmp_path / "d.npz")
    assert back.lifted.tolist() == [True, False, True]
    assert back.successes().object_ids.tolist() == ["a", "c"]
    joined = concatenate([back, _dataset(None)])
    assert joined.lifted.tolist() == [True, False, True, True, True, True]


def test_a_file_from_before_lift_outcomes_loads_as_all_lifted(tmp_path) -> None:
    np.savez(tmp_path / "old.npz", points=np.zeros((2, 4, 3), np.float32),
             wrists=np.tile(np.eye(4), (2, 1, 1)), fingers=np.zeros((2, 6), np.float32),
             object_ids=np.array(["a", "b"]), metadata=np.array("{}"))
    assert GraspDataset.load(tmp_path / "old.npz").lifted.tolist() == [True, True]


def test_outcomes_must_match_the_rows() -> None:
    with pytest.raises(DatasetError, match="one flag per grasp"):
        _dataset([True])
