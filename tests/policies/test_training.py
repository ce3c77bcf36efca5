from dataclasses import dataclass

import numpy as np
import pytest
import torch
from torch import nn

from policies.errors import DatasetError
from policies.training import seeded_generator, train_epochs


@dataclass(frozen=True)
class Settings:
    epochs: int = 30
    batch_size: int = 16
    learning_rate: float = 0.05
    weight_decay: float = 0.0


def _regression(n: int = 50) -> tuple[torch.Tensor, torch.Tensor]:
    x = torch.from_numpy(np.linspace(-1.0, 1.0, 2 * n).reshape(n, 2).astype(np.float32))
    return x, x @ torch.tensor([2.0, -1.0]) + 0.5


def _fit(settings: Settings, seed: int = 0, progress=None, progress_lines=None, seen=None):
    rng = seeded_generator(seed)
    model = nn.Linear(2, 1)
    x, y = _regression()

    def batch_losses(idx: np.ndarray) -> dict[str, torch.Tensor]:
        if seen is not None:
            seen.append(idx.copy())
        error = model(x[idx])[:, 0] - y[idx]
        return {"mse": (error**2).mean(), "mae": error.abs().mean()}

    history = train_epochs(
        model, len(y), batch_losses, settings, rng, progress, "toy", progress_lines)
    return model, history


def test_minimises_the_first_term_and_reports_every_term_per_epoch() -> None:
    model, history = _fit(Settings())
    assert list(history) == ["mse", "mae"] and all(len(v) == 30 for v in history.values())
    assert history["mse"][-1] < 0.01 * history["mse"][0]
    assert not model.training  # left in eval mode


def test_epoch_means_weight_batches_by_their_size() -> None:
    # With a zero learning rate the model never moves, so the mean over uneven batches
    # (16, 16, 16, 2) must equal the loss over all samples at once.
    model, history = _fit(Settings(epochs=2, learning_rate=0.0))
    x, y = _regression()
    with torch.no_grad():
        full = float(((model(x)[:, 0] - y) ** 2).mean())
    assert history["mse"] == pytest.approx([full, full], rel=1e-5)


def test_each_epoch_visits_every_sample_once_in_a_seeded_order() -> None:
    seen: list[np.ndarray] = []
    _, first = _fit(Settings(epochs=3), seed=4, seen=seen)
    epochs = [np.concatenate(seen[i * 4 : (i + 1) * 4]) for i in range(3)]
    assert all(sorted(order.tolist()) == list(range(50)) for order in epochs)
    assert not np.array_equal(epochs[0], epochs[1])
    _, again = _fit(Settings(epochs=3), seed=4)
    assert again == first


def test_progress_reports_about_the_asked_number_of_lines() -> None:
    lines: list[str] = []
    _fit(Settings(epochs=9), progress=lines.append, progress_lines=3)
    assert [line.split(" (")[0].rsplit(" ", 2)[0] for line in lines] == [
        "[toy] epoch 3/9", "[toy] epoch 6/9", "[toy] epoch 9/9"
    ]
    assert lines[0].startswith("[toy] epoch 3/9 mse ") and " (mae " in lines[0]
    every: list[str] = []
    _fit(Settings(epochs=4), progress=every.append)
    assert len(every) == 4


def test_refuses_an_empty_set_and_a_loss_without_terms() -> None:
    model = nn.Linear(2, 1)
    with pytest.raises(DatasetError, match="nothing to train"):
        train_epochs(model, 0, lambda idx: {}, Settings(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="no terms"):
        train_epochs(model, 5, lambda idx: {}, Settings(), np.random.default_rng(0))
