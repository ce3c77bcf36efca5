"""`tandem train hand` and `tandem eval hand-tactile` end to end, on tiny data and few trials."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from policies.hand.pipeline import SIM_CONTROLLERS, SimDataSpec
from server.cli import main as tandem
from tests.policies.hand.tiny_data import tiny_dataset


def test_train_hand_trains_on_the_hybrid_dataset_and_registers_it(tmp_path: Path, capsys,
                                                                   monkeypatch) -> None:
    import policies.hand.pipeline as pipeline

    # The generated half, as a cache of 6 trials: no simulation in this test.
    monkeypatch.setattr(pipeline, "TANDEM_DATA_DIR", tmp_path)
    for approach, constants in SIM_CONTROLLERS.items():  # one cache per approach
        tiny_dataset(12).save(SimDataSpec(trials=6).cache_path(constants, approach))
    urls = ["--database-url", f"sqlite:///{tmp_path / 'tandem.db'}",
            "--object-store-url", str(tmp_path / "store")]
    out = tmp_path / "hand.pt"
    code = tandem(["train", "hand", "--sim-trials", "6", "--epochs", "3", "--hidden", "8",
                   "--out", str(out), "--json", *urls])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    summary = json.loads(captured.out)
    assert summary["path"] == str(out) and out.is_file()
    assert summary["registered"]["label"] == "hand@1"
    assert set(summary["data"]) == {"force-controller", "operator"}  # the tiny set has both
    # Both approaches' caches were read: twice the tiny set's generated sequences.
    assert summary["data"]["force-controller"]["sequences"] == 2 * sum(
        s.source == "force-controller" for s in tiny_dataset(12).sequences)
    assert "held_out_rms" in summary["training"]
    # The storage held no teleop episodes: said so, and trained on the rest.
    assert "no teleop recordings" in captured.err


def test_eval_hand_tactile_names_a_missing_checkpoint_and_how_to_make_it(tmp_path: Path,
                                                                         capsys) -> None:
    missing = tmp_path / "hand.pt"
    code = tandem(["eval", "hand-tactile", "--conditions", "learned", "--trials", "1",
                   "--checkpoint", str(missing)])
    err = capsys.readouterr().err
    assert code == 1 and str(missing) in err and "tandem train hand" in err


@pytest.mark.slow
def test_eval_hand_tactile_prints_the_table_with_intervals(capsys) -> None:
    code = tandem(["eval", "hand-tactile", "--conditions", "no-force,resultant-force",
                   "--trials", "2", "--split", "train", "--seed", "1000"])
    out = capsys.readouterr().out
    assert code == 0
    assert "Tactile test" in out and "no-force" in out and "resultant-force" in out
    assert "95% CI" in out and "21%" in out and "70%" in out  # the seed's figures beside
