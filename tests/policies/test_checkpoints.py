from pathlib import Path

import pytest
import torch

from policies.checkpoints import Checkpoint, load_checkpoint, load_weights, save_checkpoint
from policies.errors import CheckpointError


def _saved(tmp_path: Path, kind: str = "switcher") -> tuple[Path, torch.nn.Module, str]:
    module = torch.nn.Linear(3, 2)
    path = tmp_path / "model.pt"
    saved = save_checkpoint(path, Checkpoint(kind, {"in": 3}, module.state_dict(), {"note": "x"}))
    return path, module, saved.version


def test_round_trip_keeps_weights_config_metadata_and_version(tmp_path: Path) -> None:
    path, module, version = _saved(tmp_path)
    loaded = load_checkpoint(path, "switcher")
    assert loaded.config == {"in": 3} and loaded.metadata == {"note": "x"}
    assert loaded.version == version and version.startswith("switcher-")
    other = torch.nn.Linear(3, 2)
    load_weights(other, loaded, str(path))
    assert torch.equal(other.weight, module.weight)


def test_missing_file_says_how_to_produce_it(tmp_path: Path) -> None:
    with pytest.raises(CheckpointError, match="tandem train grasp"):
        load_checkpoint(tmp_path / "nope.pt", "grasp")


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupt_file_raises_checkpoint_error(tmp_path: Path, damage: str) -> None:
    path, _, _ = _saved(tmp_path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2] if damage == "truncate" else b"not a checkpoint")
    with pytest.raises(CheckpointError, match="corrupt"):
        load_checkpoint(path, "switcher")


def test_wrong_kind_and_foreign_files_are_refused(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path, kind="grasp")
    with pytest.raises(CheckpointError, match="'grasp' model"):
        load_checkpoint(path, "switcher")
    foreign = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(1)}, foreign)
    with pytest.raises(CheckpointError, match="not a Tandem"):
        load_checkpoint(foreign, "switcher")


def test_shape_mismatch_raises_checkpoint_error(tmp_path: Path) -> None:
    path, _, _ = _saved(tmp_path)
    with pytest.raises(CheckpointError, match="does not fit"):
        load_weights(torch.nn.Linear(4, 2), load_checkpoint(path, "switcher"), str(path))


def test_numpy_metadata_is_stored_as_plain_data(tmp_path: Path) -> None:
    import numpy as np

    path = tmp_path / "m.pt"
    metadata = {"angle": np.float64(0.5), "range": (np.radians(10), 2), "ids": np.arange(3)}
    weights = torch.nn.Linear(1, 1).state_dict()
    save_checkpoint(path, Checkpoint("grasp", {"n": np.int64(3)}, weights, metadata))
    loaded = load_checkpoint(path, "grasp")
    assert loaded.metadata == {"angle": 0.5, "range": [float(np.radians(10)), 2], "ids": [0, 1, 2]}
    assert loaded.config == {"n": 3} and type(loaded.config["n"]) is int
