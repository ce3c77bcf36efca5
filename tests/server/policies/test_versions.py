"""Registering checkpoints: content-addressed upload, numbered versions, lineage, metrics."""

from __future__ import annotations

import shutil
from pathlib import Path

from policies.checkpoints import default_checkpoint_path
from server.policies.versions import checkpoint_key, register_checkpoint, shipped_label
from storage.db import Database, find_policy_version
from storage.objectstore import ObjectStore


def test_registering_uploads_the_file_and_numbers_versions_with_their_parent(
        storage: tuple[Database, ObjectStore], tmp_path: Path) -> None:
    database, store = storage
    shipped = default_checkpoint_path("switcher")
    first = register_checkpoint(database, store, "switcher", shipped, {"abs_frame_error": 4.1})
    assert first.label == "switcher@1" and first.parent is None
    assert first.checkpoint_key == checkpoint_key("switcher", shipped)
    assert first.checkpoint_key.startswith("policies/switcher/")
    assert store.get(first.checkpoint_key) == shipped.read_bytes()

    other = tmp_path / "other.pt"
    shutil.copy(default_checkpoint_path("switcher_mean_point"), other)
    second = register_checkpoint(database, store, "switcher", other)
    assert second.label == "switcher@2" and second.parent == "switcher@1"
    assert second.checkpoint_key != first.checkpoint_key  # other bytes, other key
    with database.read() as tx:
        row = find_policy_version(tx, "switcher", 2)
        assert str(row.parent_id) == first.version_id
        assert find_policy_version(tx, "switcher", 1).metrics == {"abs_frame_error": 4.1}


def test_the_same_bytes_get_the_same_key_and_a_new_version(
        storage: tuple[Database, ObjectStore]) -> None:
    database, store = storage
    shipped = default_checkpoint_path("switcher")
    a = register_checkpoint(database, store, "switcher", shipped)
    b = register_checkpoint(database, store, "switcher", shipped)
    assert a.checkpoint_key == b.checkpoint_key
    assert (a.label, b.label) == ("switcher@1", "switcher@2")
    assert shipped_label("grasp") == "grasp@shipped"


def test_the_shipped_label_names_the_file_it_ran(tmp_path: Path) -> None:
    first, second = tmp_path / "a.pt", tmp_path / "b.pt"
    first.write_bytes(b"weights one")
    second.write_bytes(b"weights two")
    # A release that replaces the shipped file changes what the recordings say.
    assert shipped_label("grasp", first).startswith("grasp@shipped+")
    assert shipped_label("grasp", first) != shipped_label("grasp", second)
    assert shipped_label("grasp", first) == shipped_label("grasp", first)
    assert shipped_label("grasp", tmp_path / "missing.pt") == "grasp@shipped"


def test_a_switcher_is_registered_only_under_the_frame_error_gate() -> None:
    from policies.switcher.evaluation import SEED_TABLE_III
    from server.policies.versions import switcher_gate_refusal

    gate = SEED_TABLE_III["default"]
    assert gate == 5.67  # Neural Teleop's default model, Table III
    good = {"n_episodes": 40, "abs_frame_error": 3.9}
    assert switcher_gate_refusal(good, gate) is None
    assert switcher_gate_refusal({**good, "abs_frame_error": 5.67}, 5.67) is None  # at the gate
    refusal = switcher_gate_refusal({**good, "abs_frame_error": 7.25}, 5.67)
    assert refusal is not None and "7.25" in refusal and "5.67" in refusal
    # Nothing held out (too few episodes) or no figure: nothing to judge it on, so refused.
    for bad in ({"n_episodes": 0, "abs_frame_error": 0.0},
                {"n_episodes": 3, "abs_frame_error": float("nan")}, {}):
        assert "no held-out episodes" in switcher_gate_refusal(bad, 5.67)
