"""`tandem train grasp` registers what it wrote: version numbers, lineage, metrics, the file."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from policies.grasp.dataset import GraspDataset
from server.cli import main as tandem
from server.policies.storage_access import open_server_storage
from storage.db import find_policy_version


def tiny_grasp_dataset(path: Path, n: int = 48) -> Path:
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.02, 0.02, (n, 64, 3)) + np.array([0.45, 0.0, 0.03])
    wrists = np.tile(np.eye(4), (n, 1, 1))
    wrists[:, :3, 3] = np.c_[np.full(n, 0.45), rng.normal(0, 0.01, n), np.full(n, 0.08)]
    fingers = np.c_[np.full(n, -1.5), rng.uniform(0, 1, (n, 4)), np.full(n, 1.0)]
    GraspDataset(points.astype(np.float32), wrists, fingers, np.array(["box"] * n),
                 metadata={"config": {"placements_per_object": 1, "executor": {"lift_steps": 12}}}
                 ).save(path)
    return path


def test_train_grasp_registers_each_checkpoint_as_the_next_version(tmp_path: Path,
                                                                   capsys) -> None:
    dataset = tiny_grasp_dataset(tmp_path / "grasps.npz")
    urls = ["--database-url", f"sqlite:///{tmp_path / 'tandem.db'}",
            "--object-store-url", str(tmp_path / "store")]
    labels = []
    for run in range(2):
        out = tmp_path / f"grasp{run}.pt"
        code = tandem(["train", "grasp", "--dataset", str(dataset), "--epochs", "2", "--seed",
                       str(run), "--out", str(out), "--json", *urls])
        summary = json.loads(capsys.readouterr().out)
        assert code == 0
        labels.append(summary["registered"]["label"])
    assert labels == ["grasp@1", "grasp@2"]
    database, store = open_server_storage(urls[1], urls[3])
    try:
        with database.read() as tx:
            first, second = find_policy_version(tx, "grasp", 1), find_policy_version(tx, "grasp", 2)
            assert second.parent_id == first.id
            assert second.metrics["training"]["n_grasps"] == 48
            assert store.get(second.checkpoint_key) == (tmp_path / "grasp1.pt").read_bytes()
    finally:
        database.close()
    # --no-register writes the file only.
    code = tandem(["train", "grasp", "--dataset", str(dataset), "--epochs", "1", "--no-register",
                   "--out", str(tmp_path / "solo.pt"), "--json", *urls])
    assert code == 0 and json.loads(capsys.readouterr().out)["registered"] is None
    assert (tmp_path / "solo.pt").is_file()
    # The checkpoint keeps how its lift tests were run.
    from policies.grasp.checkpoint import load_grasp_model

    _, checkpoint = load_grasp_model(tmp_path / "solo.pt")
    assert checkpoint.metadata["synthesis_config"] == {"placements_per_object": 1,
                                                       "executor": {"lift_steps": 12}}


def test_train_grasp_refuses_a_bad_number_of_synthesis_objects(capsys) -> None:
    for bad in ("-1", "101", "four"):
        try:
            code = tandem(["train", "grasp", "--extra-objects", bad])
        except SystemExit as exit_:  # argparse's own exit
            code = exit_.code
        assert code == 2, bad
        assert "--extra-objects" in capsys.readouterr().err


def test_train_switcher_reads_recordings_by_default_and_says_when_there_are_none(
        tmp_path: Path, capsys) -> None:
    """The shipped switcher is trained on recordings read back from storage, so that is what
    `tandem train switcher` does unless told `--data sim`; an empty store is a clear refusal."""
    urls = ["--database-url", f"sqlite:///{tmp_path / 'tandem.db'}",
            "--object-store-url", str(tmp_path / "store")]
    code = tandem(["train", "switcher", "--epochs", "1", "--out-dir", str(tmp_path / "out"), *urls])
    err = capsys.readouterr().err
    assert code == 1
    assert "0 assist-manual recordings" in err and "tandem collect switcher" in err
    assert "--data sim" in err
    assert not (tmp_path / "out").exists()
