"""`tandem eval grasp` end to end: the shipped checkpoint on the held-out objects, in the real
simulator, with the closed-loop retry counted apart from first attempts."""

from __future__ import annotations

import json

import pytest

from server.cli import main as tandem

# Table II's quality floor: `tandem eval grasp` on the 7 held-out objects x 5 placements of seed 0
# (35 first attempts a mode), the shipped checkpoint, both modes. Each floor is the documented
# rate p (docs/benchmarks.md, "Grasp policy (Table II)", seeds 0-15) less two binomial standard
# errors at n = 35, rounded down: floor(35 (p - 2 sqrt(p (1 - p) / 35))).
#   autonomous: p = 537/560 = 0.959, SE = 0.0335, 35 (0.959 - 0.067) = 31.2 -> 31 (88.6 %)
#   shared (the operator beside the object): p = 535/559 = 0.957, SE = 0.0343,
#       35 (0.957 - 0.069) = 31.1 -> 31
# (A policy at the documented rate lands below 31 with probability 1.4 % / 1.6 %, exact binomial.)
# Measured on this machine (2026-12-24): seed 0 autonomous 33/35 and shared 34/35, the same in
# two runs (seed 1: 32/35 and 32/35); the test takes ~30 s. A broken policy is far below:
# random CVAE weights with the shipped scorer lifted 0/35 in both modes (no feasible grasp),
# the top-down heuristic 0/35 in both.
TABLE_II_SEED = 0
TABLE_II_TRIALS = 5
TABLE_II_FLOORS = {"autonomous": 31, "shared": 31}


@pytest.mark.slow
def test_eval_grasp_meets_its_floors_and_counts_retries_apart(
        capsys: pytest.CaptureFixture[str]) -> None:
    code = tandem(["eval", "grasp", "--methods", "cvae", "--modes", "autonomous,shared",
                   "--trials", str(TABLE_II_TRIALS), "--seed", str(TABLE_II_SEED),
                   "--retries", "1", "--json"])
    assert code == 0
    results = {r["mode"]: r for r in json.loads(capsys.readouterr().out)["results"]}
    assert list(results) == ["autonomous", "shared"]
    for mode, floor in TABLE_II_FLOORS.items():
        result = results[mode]
        assert result["method"] == "cvae" and result["retries"] == 1
        per_object = result["per_object"]
        assert len(per_object) == 7  # the held-out objects
        assert result["trials"] == sum(played for _, played in per_object.values())
        assert result["successes"] == sum(wins for wins, _ in per_object.values())
        # Every placement is a trial, but for a shared one whose operator pose is unreachable.
        assert result["trials"] == 7 * TABLE_II_TRIALS or (
            mode == "shared" and result["trials"] >= 7 * TABLE_II_TRIALS - 2), result["trials"]
        assert result["successes"] >= floor, (mode, per_object, result["failures"])
        # Every first attempt that failed says why; each failed execution was retried once.
        assert sum(result["failures"].values()) == result["trials"] - result["successes"]
        assert result["retried"] == (result["trials"] - result["successes"]
                                     - result["failures"].get("no_feasible_grasp", 0))
        # A retry can only add lifts to the first attempts, never replace them.
        assert result["successes"] <= result["successes_with_retry"] <= result["trials"]
        assert result["success_rate_with_retry"] >= result["success_rate"]
        assert result["success_rate"] == result["successes"] / result["trials"]


def test_eval_grasp_rejects_an_unknown_method(capsys: pytest.CaptureFixture[str]) -> None:
    assert tandem(["eval", "grasp", "--methods", "oracle", "--trials", "1"]) != 0
    assert "oracle" in capsys.readouterr().err


def test_eval_grasp_rejects_a_negative_retry_count(capsys: pytest.CaptureFixture[str]) -> None:
    assert tandem(["eval", "grasp", "--retries", "-1", "--trials", "1"]) != 0
    assert "retries must be >= 0" in capsys.readouterr().err


# --------------------------------------------------------------------------- eval switcher
# On a fresh clone (no database, no recordings) `tandem eval switcher` evaluates the shipped
# checkpoints on the shipped held-out features; the figures are docs/benchmarks.md's "Table III
# out of the box".
TABLE_III_OUT_OF_THE_BOX = {"default": 1.175, "camera_frame": 1.6375, "mean_point": 1.225,
                            "ee_pose": 1.1875}


@pytest.fixture()
def fresh_clone(tmp_path, monkeypatch: pytest.MonkeyPatch):
    """The server settings of a fresh clone: an empty data directory, no database URL."""
    data = tmp_path / "data"
    monkeypatch.setenv("TANDEM_DATA_DIR", str(data))
    monkeypatch.delenv("TANDEM_DATABASE_URL", raising=False)
    monkeypatch.delenv("TANDEM_OBJECT_STORE_URL", raising=False)
    return data


def _one_line(err: str) -> str:
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_eval_switcher_out_of_the_box_uses_the_shipped_held_out_features(
        fresh_clone, capsys: pytest.CaptureFixture[str]) -> None:
    from policies.switcher.checkpoint import load_switcher
    from policies.switcher.evaluation import evaluate_switcher
    from policies.switcher.heldout import HELDOUT_FEATURES_PATH, load_heldout_features
    from policies.switcher.pipeline import checkpoint_path

    assert tandem(["eval", "switcher", "--json", "--thresholds", "0.85,0.9"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert not fresh_clone.exists()  # no storage was opened, let alone created
    source = report["held_out_source"]
    assert source["kind"] == "features" and source["path"] == str(HELDOUT_FEATURES_PATH)
    assert source["own"] is True
    assert report["held_out_episodes"] == 80 and report["frame_seconds"] == pytest.approx(0.05)
    rows = {r["variant"]: r for r in report["rows"]}
    assert list(rows) == ["default", "camera_frame", "mean_point", "ee_pose"]
    # Exactly what the evaluation gives on the file, and the documented figures (to within two
    # episodes moving by a frame: another CPU may round a probability differently).
    episodes = load_heldout_features().episodes
    for variant, row in rows.items():
        assert row["n_episodes"] == 80 and row["episode_ids"] == rows["default"]["episode_ids"]
        direct = evaluate_switcher(load_switcher(checkpoint_path(variant))[0], episodes)
        assert row["abs_frame_error"] == direct.abs_frame_error
        assert row["threshold_fire_rate"] == direct.threshold_fire_rate
        assert row["abs_frame_error"] == pytest.approx(TABLE_III_OUT_OF_THE_BOX[variant],
                                                       abs=0.025)
    # The paired differences are the rows' differences, with the mean inside its interval.
    paired = {d["variant"]: d for d in report["paired_vs_default"]}
    assert set(paired) == {"camera_frame", "mean_point", "ee_pose"}
    for variant, d in paired.items():
        assert d["baseline"] == "default" and d["n_episodes"] == 80
        assert d["mean"] == pytest.approx(rows[variant]["abs_frame_error"]
                                          - rows["default"]["abs_frame_error"])
        assert d["low"] <= d["mean"] <= d["high"]
    # The sweep of the deployed rule: at 0.9 it is the default row's own figure.
    sweep = report["threshold_sweep"]
    assert [t["threshold"] for t in sweep] == [0.85, 0.9]
    assert sweep[0]["fire_rate"] >= sweep[1]["fire_rate"]
    assert sweep[1]["fire_rate"] == rows["default"]["threshold_fire_rate"]
    assert sweep[1]["abs_frame_error"] == rows["default"]["threshold_frame_error"]

    # The table as printed: every variant, the paired differences, the sweep.
    assert tandem(["eval", "switcher", "--thresholds", "0.9"]) == 0
    text = capsys.readouterr().out
    assert f"held-out episodes: {HELDOUT_FEATURES_PATH}" in text
    assert "Table III (held-out 80 episodes, 20 Hz)" in text
    for variant, row in rows.items():
        assert f"{variant:<14}{row['abs_frame_error']:>14.2f}" in text
    assert "ablation minus default" in text and "threshold" in text


def _checkpoint_copy(directory) -> None:
    import shutil

    from policies.checkpoints import CHECKPOINT_DIR

    directory.mkdir()
    for path in CHECKPOINT_DIR.glob("switcher*.pt"):
        shutil.copy(path, directory / path.name)


def test_eval_switcher_refuses_a_missing_or_damaged_feature_file_in_one_line(
        fresh_clone, tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    code = tandem(["eval", "switcher", "--heldout-features", str(tmp_path / "absent.npz")])
    assert code == 1
    assert "no switcher held-out features at" in _one_line(capsys.readouterr().err)
    damaged = tmp_path / "damaged.npz"
    damaged.write_bytes(b"PK\x03\x04 not really a zip")
    assert tandem(["eval", "switcher", "--heldout-features", str(damaged)]) == 1
    assert "not a readable switcher held-out feature file" in _one_line(capsys.readouterr().err)
    # The file found beside the checkpoints, damaged: an error, never silently another source.
    checkpoints = tmp_path / "checkpoints"
    _checkpoint_copy(checkpoints)
    (checkpoints / "switcher_heldout.npz").write_bytes(damaged.read_bytes())
    assert tandem(["eval", "switcher", "--checkpoint-dir", str(checkpoints)]) == 1
    assert "not a readable switcher held-out feature file" in _one_line(capsys.readouterr().err)


def test_eval_switcher_without_features_or_recordings_says_how_to_get_either(
        fresh_clone, tmp_path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    from policies.switcher import heldout

    monkeypatch.setattr(heldout, "HELDOUT_FEATURES_PATH", tmp_path / "not-shipped.npz")
    checkpoints = tmp_path / "checkpoints"
    _checkpoint_copy(checkpoints)
    assert tandem(["eval", "switcher", "--checkpoint-dir", str(checkpoints)]) == 1
    err = _one_line(capsys.readouterr().err)
    assert f"the held-out features {tmp_path / 'not-shipped.npz'} are missing" in err
    assert "tandem collect switcher-heldout" in err and "--database-url" in err


def test_eval_switcher_with_storage_named_reads_the_recordings(
        fresh_clone, tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    # Storage given by URL is where the held-out recordings are read, not the shipped file:
    # an empty one holds none of them.
    code = tandem(["eval", "switcher", "--database-url", f"sqlite:///{tmp_path / 'own.db'}",
                   "--object-store-url", str(tmp_path / "store")])
    assert code == 1
    assert "80 of the 80 episodes asked for are not in this database" in _one_line(
        capsys.readouterr().err)
    assert tandem(["eval", "switcher", "--heldout-features", "x.npz",
                   "--database-url", "sqlite:///x.db"]) == 2
    assert "not both" in capsys.readouterr().err
