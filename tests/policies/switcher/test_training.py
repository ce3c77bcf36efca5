import numpy as np

from policies.switcher.evaluation import evaluate_switcher
from policies.switcher.training import SwitcherTrainConfig, train_switcher
from tests.policies.switcher.tiny_episodes import tiny_episodes

CONFIG = SwitcherTrainConfig(
    epochs=20, batch_size=64, learning_rate=3e-3, point_widths=(16, 32), head_widths=(64,),
    n_points=32,
)


def _label_entropy(episodes) -> float:
    # BCE against soft labels cannot go below their entropy; progress is the gap above it.
    y = np.clip(np.concatenate([e.labels() for e in episodes]).astype(np.float64), 1e-12, 1 - 1e-12)
    return float(np.mean(-(y * np.log(y) + (1 - y) * np.log(1 - y))))


def test_bce_falls_and_the_switch_is_found_on_new_episodes() -> None:
    train = tiny_episodes(24, seed=0)
    model, report = train_switcher(train, "default", CONFIG)
    assert report.n_frames == 24 * 60 and len(report.epoch_losses) == CONFIG.epochs
    floor = _label_entropy(train)
    assert report.epoch_losses[-1] - floor < 0.5 * (report.epoch_losses[0] - floor)
    held_out = tiny_episodes(8, seed=1)
    result = evaluate_switcher(model, held_out)
    # Guessing the mean switch frame of the training set for every episode is the bar to beat.
    mean_frame = np.mean([e.switch_frame for e in train])
    guess = np.mean([abs(mean_frame - e.switch_frame) for e in held_out])
    assert result.abs_frame_error < guess
    assert np.isclose(result.abs_time_error, result.abs_frame_error * 0.05)
    assert len(result.frame_errors) == 8
    assert np.isclose(np.mean(result.frame_errors), result.abs_frame_error)
    assert result.episode_ids == tuple(e.episode_id for e in held_out)


def _evaluation(variant: str, errors: list[int], ids: tuple[str, ...] | None = None):
    from policies.switcher.evaluation import SwitcherEvaluation

    ids = ids or tuple(f"ep{i}" for i in range(len(errors)))
    return SwitcherEvaluation(variant, len(errors), float(np.mean(errors)), 0.0, 0.0, None, 0.0,
                              0.9, ids, tuple(errors))


def test_paired_differences_are_per_episode_with_a_bootstrap_interval() -> None:
    import pytest

    from policies.errors import DatasetError
    from policies.switcher.evaluation import paired_difference

    default = _evaluation("default", [1, 2, 1, 0, 3, 1, 2, 1])
    worse = _evaluation("mean_point", [3, 4, 3, 2, 5, 3, 4, 3])  # 2 frames worse on every episode
    d = paired_difference(default, worse)
    assert d.variant == "mean_point" and d.baseline == "default" and d.n_episodes == 8
    assert (d.mean, d.low, d.high) == pytest.approx((2.0, 2.0, 2.0))
    # One bad episode: a positive mean, but an interval that reaches 0.
    outlier = _evaluation("camera_frame", [1, 2, 1, 0, 3, 1, 2, 31])
    d = paired_difference(default, outlier)
    assert d.mean == pytest.approx(30 / 8) and d.low <= 0.0 < d.high
    with pytest.raises(DatasetError, match="same episodes"):
        other_ids = tuple(f"x{i}" for i in range(8))
        paired_difference(default, _evaluation("ee_pose", [1] * 8, other_ids))


def test_a_threshold_sweep_reports_fires_errors_and_early_fires() -> None:
    import pytest

    from policies.errors import DatasetError
    from policies.switcher.evaluation import sweep_traces

    ramp = np.r_[np.linspace(0.0, 0.86, 30), 0.95, np.full(9, 0.2)]  # peaks at frame 30
    early = np.r_[np.zeros(5), 0.88, np.zeros(34)]  # a blip 25 frames before its press
    flat = np.full(40, 0.5)  # never sure
    low, mid, high = sweep_traces([(ramp, 30), (early, 30), (flat, 30)], [0.4, 0.87, 0.9])
    # 0.4: every episode fires, all of them early: the ramp 16 frames before its press (at
    # frame 14), the blip at 5, the flat one at its first frame.
    assert int(np.flatnonzero(ramp > 0.4)[0]) == 14
    assert low.fire_rate == 1.0 and low.early_rate == 1.0
    assert low.signed_frame_error == pytest.approx((-16 - 25 - 30) / 3)
    # 0.87: the ramp only at its peak; the blip, 25 frames early.
    assert mid.fire_rate == pytest.approx(2 / 3) and mid.abs_frame_error == pytest.approx(12.5)
    assert mid.signed_frame_error == pytest.approx(-12.5) and mid.early_rate == 0.5
    # 0.9: the ramp alone, at the press.
    assert high.fire_rate == pytest.approx(1 / 3) and high.abs_frame_error == 0.0
    assert high.early_rate == 0.0
    (never,) = sweep_traces([(flat, 30)], [0.6])
    assert never.fire_rate == 0.0 and never.abs_frame_error is None and never.early_rate is None
    for bad in ([0.0], [1.0], []):
        with pytest.raises(DatasetError, match="thresholds"):
            sweep_traces([(flat, 30)], bad)


def test_the_sweep_at_the_seed_threshold_is_the_evaluation_s_own_rule() -> None:
    from policies.switcher.evaluation import threshold_sweep

    model, _ = train_switcher(tiny_episodes(24, seed=0), "default", CONFIG)
    held_out = tiny_episodes(8, seed=1)
    result = evaluate_switcher(model, held_out, threshold=0.6)
    (row,) = threshold_sweep(model, held_out, [0.6])
    assert row.fire_rate == result.threshold_fire_rate
    assert row.abs_frame_error == result.threshold_frame_error
