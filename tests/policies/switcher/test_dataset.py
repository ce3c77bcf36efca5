from pathlib import Path

import numpy as np
import pytest

from policies.errors import DatasetError
from policies.switcher.dataset import load_episodes, save_episodes, split_episodes
from tests.policies.switcher.tiny_episodes import tiny_episodes


def test_split_is_twenty_percent_by_episode_id_whatever_the_order() -> None:
    episodes = tiny_episodes(50)
    train, held_out = split_episodes(episodes)
    assert len(train) == 40 and len(held_out) == 10
    assert not {e.episode_id for e in train} & {e.episode_id for e in held_out}
    _, shuffled = split_episodes(list(reversed(episodes)))
    assert [e.episode_id for e in shuffled] == [e.episode_id for e in held_out]


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    episodes = tiny_episodes(3, frames=20, points=8)
    save_episodes(tmp_path / "e.npz", episodes)
    loaded = load_episodes(tmp_path / "e.npz")
    assert [e.episode_id for e in loaded] == [e.episode_id for e in episodes]
    for a, b in zip(loaded, episodes, strict=True):
        assert a.switch_frame == b.switch_frame and np.array_equal(a.points, b.points)
    with pytest.raises(DatasetError):
        load_episodes(tmp_path / "missing.npz")
