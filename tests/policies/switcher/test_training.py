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
    assert len(result.frame_errors) == 8 and np.isclose(np.mean(result.frame_errors), result.abs_frame_error)
    assert result.episode_ids == tuple(e.episode_id for e in held_out)


def _evaluation(variant: str, errors: list[int], ids: tuple[str, ...] | None = None):
    from policies.switcher.evaluation import SwitcherEvaluation

    ids = ids or tuple(f"ep{i}" for i in range(len(errors)))
    return SwitcherEvaluation(variant, len(errors), float(np.mean(errors)), 0.0, 0.0, None, 0.0, 0.9,
                              ids, tuple(errors))


def test_paired_differences_are_per_episode_with_a_bootstrap_interval() -> None:
    import pytest

    from policies.errors import DatasetError
    from policies.switcher.evaluation import paired_difference

    default = _evaluation("default", [1, 2, 1, 0, 3, 1, 2, 1])
    worse = _evaluation("mean_point", [3, 4, 3, 2, 5, 3, 4, 3])  # 2 frames worse on every episode
    d = paired_difference(default, worse)
    assert d.variant == "mean_point" and d.baseline == "default" and d.n_episodes == 8
    assert d.mean == pytest.approx(2.0) and d.low == pytest.approx(2.0) and d.high == pytest.approx(2.0)
    # One bad episode: a positive mean, but an interval that reaches 0.
    outlier = _evaluation("camera_frame", [1, 2, 1, 0, 3, 1, 2, 31])
    d = paired_difference(default, outlier)
    assert d.mean == pytest.approx(30 / 8) and d.low <= 0.0 < d.high
    with pytest.raises(DatasetError, match="same episodes"):
        paired_difference(default, _evaluation("ee_pose", [1] * 8, tuple(f"x{i}" for i in range(8))))
