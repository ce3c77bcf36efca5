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
