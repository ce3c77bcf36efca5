"""The held-out feature file beside the switcher checkpoints: its round trip, the one-line
errors for a missing or damaged file, and the shipped switcher's quality floor on the shipped
held-out set (docs/benchmarks.md, "Table III out of the box")."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from policies.errors import DatasetError
from policies.switcher.checkpoint import load_switcher
from policies.switcher.evaluation import SwitcherEvaluation, evaluate_switcher
from policies.switcher.heldout import (
    HELDOUT_FEATURES_PATH,
    load_heldout_features,
    save_heldout_features,
)
from policies.switcher.model import SwitcherNet
from tests.policies.switcher.tiny_episodes import tiny_episodes


def test_round_trip_keeps_what_the_four_variants_consume(tmp_path: Path) -> None:
    episodes = tiny_episodes(3, frames=20, points=16)
    path = save_heldout_features(tmp_path / "h.npz", episodes, ["a", "b", "c"], {"note": "x"},
                                 n_points=8)
    loaded = load_heldout_features(path)
    assert loaded.stands_for == ("a", "b", "c") and loaded.provenance == {"note": "x"}
    for got, want in zip(loaded.episodes, episodes, strict=True):
        assert got.episode_id == want.episode_id and got.switch_frame == want.switch_frame
        assert got.control_dt == want.control_dt
        assert got.points.shape == (20, 8, 3)  # the first 8 points of each cloud
        # float16 clouds: within half a float16 step (< 0.25 mm below 1 m) of the original.
        assert np.abs(got.points - want.points[:, :8]).max() < 2.5e-4
        assert np.allclose(got.joint_q, want.joint_q, atol=1e-6)
        assert np.allclose(got.ee_pose, want.ee_pose, atol=1e-6)
        assert np.array_equal(got.camera_pose, want.camera_pose)
        for variant in ("default", "camera_frame", "mean_point", "ee_pose"):
            assert got.features(variant).vector.shape == want.features(variant).vector.shape
    assert loaded.belongs_to({"held_out_episode_ids": ["c", "a", "b"]})
    assert not loaded.belongs_to({"held_out_episode_ids": ["a", "b"]})
    assert not loaded.belongs_to({})
    with pytest.raises(DatasetError, match="fewer than 32 points"):
        save_heldout_features(tmp_path / "x.npz", episodes, ["a", "b", "c"], n_points=32)
    with pytest.raises(DatasetError, match="2 held-out ids for 3 episodes"):
        save_heldout_features(tmp_path / "x.npz", episodes, ["a", "b"])


def _one_line_error(path: Path, match: str) -> None:
    with pytest.raises(DatasetError, match=match) as caught:
        load_heldout_features(path)
    assert "\n" not in str(caught.value)


def test_missing_or_damaged_files_are_one_line_errors(tmp_path: Path) -> None:
    _one_line_error(tmp_path / "absent.npz", "no switcher held-out features at")
    good = save_heldout_features(tmp_path / "good.npz", tiny_episodes(2, frames=10, points=8),
                                 ["a", "b"], n_points=8)
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a feature file at all")
    _one_line_error(garbage, "not a readable switcher held-out feature file")
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    _one_line_error(truncated, "not a readable switcher held-out feature file")
    # A readable .npz that is not one: another array file, and one whose lengths do not add up.
    other = tmp_path / "other.npz"
    np.savez(other, points=np.zeros((3, 8, 3)))
    _one_line_error(other, "not a readable switcher held-out feature file")
    with np.load(good) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["lengths"] = arrays["lengths"] + 1
    bad_lengths = tmp_path / "bad_lengths.npz"
    np.savez(bad_lengths, **arrays)
    _one_line_error(bad_lengths, "lengths add up to 22 frames, the arrays have 20")
    arrays["lengths"] = arrays["lengths"] - 1
    arrays["points"] = arrays["points"].copy()
    arrays["points"][0, 0, 0] = np.nan
    non_finite = tmp_path / "non_finite.npz"
    np.savez(non_finite, **arrays)
    _one_line_error(non_finite, "points has non-finite entries")
    assert zipfile.is_zipfile(good)  # the good file itself is left as it was


# The quality floor of the shipped switcher on the shipped held-out features. Measured and
# documented (docs/benchmarks.md, "Table III out of the box"): the default's abs frame error is
# 1.175 frames (94 frames over the 80 episodes) and it fires at p > 0.9 in 55 of the 80.
# Evaluating a fixed checkpoint on a fixed file is deterministic, so the margins are not for noise
# in the measurement but for what a release may change on purpose and must not fail for: a
# refactor of the features or the PointNet that rounds differently, another BLAS. Re-recording
# the held-out episodes moved the figure by 1.19x (1.40 -> 1.175), the training seed moves it by
# up to 1.21x on the same split (1.19-1.44), storing the clouds as float16 by 0.04 frames; the
# bound allows 1.5x. Switch frames read one frame early (2.10 frames), a missing input
# normalisation (9.0) or random weights (9-32 over five seeds) fail it. The fire rate may fall to
# 44 of 80 episodes (11 fewer, 2.6 binomial standard deviations at 69 %) before it fails; every
# broken model above fires in none.
DOCUMENTED_FRAME_ERROR = 1.175
MAX_FRAME_ERROR = 1.5 * DOCUMENTED_FRAME_ERROR
MIN_FIRE_RATE = 44 / 80


def _floor_failures(evaluation: SwitcherEvaluation) -> list[str]:
    failures = []
    if not evaluation.abs_frame_error <= MAX_FRAME_ERROR:
        failures.append(f"abs frame error {evaluation.abs_frame_error:.2f} > {MAX_FRAME_ERROR:.2f}")
    if not evaluation.threshold_fire_rate >= MIN_FIRE_RATE:
        failures.append(f"fires in {evaluation.threshold_fire_rate:.0%} < {MIN_FIRE_RATE:.0%}")
    return failures


@pytest.mark.slow
def test_shipped_switcher_meets_its_floor_on_the_shipped_held_out_set() -> None:
    held_out = load_heldout_features(HELDOUT_FEATURES_PATH)
    model, checkpoint = load_switcher()
    assert held_out.belongs_to(checkpoint.metadata)  # the file is this checkpoint's held-out set
    assert len(held_out.episodes) == 80
    torch.set_num_threads(1)
    evaluation = evaluate_switcher(model, held_out.episodes, threshold=0.9)
    assert _floor_failures(evaluation) == []

    # The floor can fail: the same network with random weights (and the shipped input
    # normalisation, so its inputs are well scaled) is far outside it.
    torch.manual_seed(0)
    random = SwitcherNet.from_config(checkpoint.config)
    random.load_state_dict({k: v for k, v in model.state_dict().items()
                            if k in ("point_center", "point_scale", "vector_mean", "vector_std")},
                           strict=False)
    failed = evaluate_switcher(random.eval(), held_out.episodes, threshold=0.9)
    assert len(_floor_failures(failed)) == 2, failed
