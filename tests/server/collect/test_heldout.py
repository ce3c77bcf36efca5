"""`tandem collect switcher-heldout`: which seeds and operators the shipped switcher's held-out
episodes were, the sessions that play them again, and the file the shipped set came from."""

from __future__ import annotations

from pathlib import Path

import pytest

from policies.checkpoints import load_checkpoint
from policies.errors import DatasetError
from policies.switcher.checkpoint import default_switcher_path
from policies.switcher.heldout import HELDOUT_FEATURES_PATH, load_heldout_features
from server.cli import main as tandem
from server.collect.heldout import (
    SHIPPED_COLLECTION,
    collect_heldout,
    held_out_plan,
    replays,
    write_heldout_features,
)


@pytest.fixture(scope="module")
def metadata() -> dict:
    return load_checkpoint(default_switcher_path(), "switcher").metadata


def test_the_shipped_held_out_episodes_are_seeds_the_training_never_played(metadata) -> None:
    plan = held_out_plan(metadata)
    assert [e.original_id for e in plan] == metadata["held_out_episode_ids"]
    # Every one of the 400 recordings, mapped the same way: 400 different seeds, so the 80
    # held-out scenes (object, placement, camera mount, operator decisions) are not trained on.
    everything = held_out_plan({**metadata, "held_out_episode_ids":
                                metadata["trained_on"]["episode_ids"]})
    seeds = [e.seed for e in everything]
    assert len(set(seeds)) == 400
    assert {e.seed for e in plan} <= set(seeds)
    # The first session of the third command (the novice on VR, seed 7000) and its episode 13.
    first = next(e for e in plan if e.original_id == "01a2a3d8-78ff-7099-b9d6-0dc9ff4d3344-0013")
    assert first.seed == 7013 and first.command == SHIPPED_COLLECTION[2]
    assert (first.command.device, first.command.skill, first.command.patience_s) == \
        ("vr", "novice", 25.0)
    # The last operator of an 80-episode command played 26 episodes, seeds 25000-25025.
    last = [e.seed for e in everything if 25000 <= e.seed < 26000]
    assert sorted(last) == list(range(25000, 25026))


def test_replays_play_each_held_out_seed_once(metadata) -> None:
    plan = held_out_plan(metadata)
    sessions = replays(plan)
    played = [r.seed + k for r in sessions for k in range(r.episodes)]
    assert sorted(played) == sorted(e.seed for e in plan)
    by_seed = {e.seed: e.command for e in plan}
    assert all(by_seed[r.seed + k] == r.command for r in sessions for k in range(r.episodes))
    assert len(sessions) == 68  # runs of consecutive held-out indices share a session


def test_a_checkpoint_not_made_by_the_shipped_collection_is_refused(metadata) -> None:
    ids = metadata["trained_on"]["episode_ids"]
    fewer = {**metadata, "trained_on": {**metadata["trained_on"], "episode_ids": ids[1:]}}
    with pytest.raises(DatasetError, match="holds 2[67] of the checkpoint's episodes"):
        held_out_plan(fewer)
    with pytest.raises(DatasetError, match="no recorded training episodes"):
        held_out_plan({"trained_on": {"source": "sim-generator"}, "held_out_episode_ids": ["x"]})
    with pytest.raises(DatasetError, match="not a <session id>-<index>"):
        held_out_plan({**metadata, "held_out_episode_ids": ["tiny-0-1"]})


def test_the_shipped_feature_file_is_this_plans_recording(metadata) -> None:
    shipped = load_heldout_features(HELDOUT_FEATURES_PATH)
    plan = held_out_plan(metadata)
    assert shipped.stands_for == tuple(e.original_id for e in plan)
    assert shipped.provenance["seeds"] == [e.seed for e in plan]
    assert shipped.provenance["checkpoint"] == load_checkpoint(
        default_switcher_path(), "switcher").version


def test_a_checkpoint_without_recordings_is_refused_before_a_server_starts(
        tmp_path: Path, capsys) -> None:
    from policies.switcher.checkpoint import save_switcher
    from policies.switcher.model import SwitcherNet

    path = tmp_path / "switcher.pt"
    save_switcher(path, SwitcherNet("default", 13), {"trained_on": {"source": "sim-generator"}})
    code = tandem(["collect", "switcher-heldout", "--checkpoint", str(path),
                   "--data-dir", str(tmp_path / "data")])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "no recorded training episodes" in err
    assert not (tmp_path / "data").exists()


@pytest.mark.slow
def test_one_held_out_seed_recorded_again_through_a_server(metadata, tmp_path: Path) -> None:
    plan = [e for e in held_out_plan(metadata) if e.seed == 6000]  # VR expert, a session's first
    data = tmp_path / "data"
    found, report = collect_heldout(plan, data, concurrency=1, progress=lambda m: None)
    assert report.recorded == 1 and report.missing_seeds == [] and report.sessions_played == 1
    path = write_heldout_features(tmp_path / "h.npz", plan, found, "switcher-test", {})
    features = load_heldout_features(path)
    (episode,) = features.episodes
    assert features.stands_for == (plan[0].original_id,)
    assert 0 < episode.switch_frame < episode.n_frames and episode.points.shape[1:] == (128, 3)
    assert features.provenance["seeds"] == [6000]
    # Run again on the same data directory: the seed is there, nothing is played.
    again, report = collect_heldout(plan, data, concurrency=1, progress=lambda m: None)
    assert report.already_recorded == 1 and report.sessions_played == 0
    assert again[6000].episode_id == episode.episode_id
