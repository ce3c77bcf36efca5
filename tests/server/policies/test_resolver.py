"""Which checkpoints a new session runs: the promoted version, else shipped; broken ones
refused."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from policies.checkpoints import default_checkpoint_path
from server.policies.resolver import PolicyResolver
from server.policies.versions import register_checkpoint
from server.worker.assist.loading import PolicyUnavailable
from storage.db import Database, register_policy_version
from storage.db.releases import promote_version
from storage.objectstore import ObjectStore


@pytest.fixture
def shipped_dir(tmp_path: Path) -> Path:
    """A shipped-checkpoint directory holding the real shipped grasp policy only."""
    directory = tmp_path / "shipped"
    directory.mkdir()
    shutil.copy(default_checkpoint_path("grasp"), directory / "grasp.pt")
    return directory


def resolver_for(storage: tuple[Database, ObjectStore], tmp_path: Path, shipped_dir: Path
                 ) -> PolicyResolver:
    database, store = storage
    return PolicyResolver(database, store, tmp_path / "cache", shipped_dir)


def test_with_nothing_registered_sessions_run_the_shipped_files(storage, tmp_path, shipped_dir
                                                                ) -> None:
    resolver = resolver_for(storage, tmp_path, shipped_dir)
    manual = resolver.for_mode("assist-manual")
    assert manual.grasp is not None and manual.grasp.label.startswith("grasp@shipped+")
    assert manual.grasp.path == shipped_dir / "grasp.pt"
    assert manual.switcher is None  # assist-manual runs without a switcher when none exists
    with pytest.raises(PolicyUnavailable, match="none is promoted.*tandem train switcher"):
        resolver.for_mode("assist-neural")
    teleop = resolver.for_mode("teleop")
    assert teleop.grasp is None and teleop.switcher is None


def test_the_promoted_version_is_fetched_once_and_labelled(storage, tmp_path,
                                                                    shipped_dir) -> None:
    database, store = storage
    resolver = resolver_for(storage, tmp_path, shipped_dir)
    register_checkpoint(database, store, "switcher", default_checkpoint_path("switcher"),
                        promote=True)
    registered = register_checkpoint(database, store, "switcher",
                                     default_checkpoint_path("switcher_ee_pose"), promote=True)
    policies = resolver.for_mode("assist-neural")
    assert policies.switcher is not None and policies.switcher.label == "switcher@2"
    assert policies.switcher.path == tmp_path / "cache" / registered.checkpoint_key
    assert policies.switcher.path.read_bytes() == default_checkpoint_path(
        "switcher_ee_pose").read_bytes()
    assert policies.grasp is not None and policies.grasp.label.startswith("grasp@shipped+")
    # The cache is keyed by the (immutable) object key: no second download.
    store.delete(registered.checkpoint_key)
    again = resolver.for_mode("assist-neural")
    assert again.switcher == policies.switcher


def test_a_registered_version_missing_from_the_store_refuses_the_session(storage, tmp_path,
                                                                         shipped_dir) -> None:
    database, store = storage
    register_checkpoint(database, store, "grasp", shipped_dir / "grasp.pt", promote=True)
    with database.transaction() as tx:
        gone = register_policy_version(tx, kind="grasp", checkpoint_key="policies/grasp/gone.pt")
        promote_version(tx, "grasp", gone.id, actor="test")
    resolver = resolver_for(storage, tmp_path, shipped_dir)
    with pytest.raises(PolicyUnavailable, match=r"grasp@2.*cannot be fetched.*gone\.pt"):
        resolver.for_mode("assist-manual")


def test_an_unreadable_registered_version_refuses_and_is_not_kept(storage, tmp_path,
                                                                  shipped_dir) -> None:
    database, store = storage
    store.put_bytes("policies/grasp/corrupt.pt", b"not a checkpoint")
    with database.transaction() as tx:
        bad = register_policy_version(tx, kind="grasp", checkpoint_key="policies/grasp/corrupt.pt")
        promote_version(tx, "grasp", bad.id, actor="test")
    resolver = resolver_for(storage, tmp_path, shipped_dir)
    with pytest.raises(PolicyUnavailable, match="grasp@1.*unreadable"):
        resolver.for_mode("assist-manual")
    assert not (tmp_path / "cache" / "policies/grasp/corrupt.pt").exists()
    # A version of another kind is not a grasp policy either.
    store.put_file("policies/grasp/a-switcher.pt", default_checkpoint_path("switcher"))
    with database.transaction() as tx:
        other = register_policy_version(tx, kind="grasp",
                                        checkpoint_key="policies/grasp/a-switcher.pt")
        promote_version(tx, "grasp", other.id, actor="test")
    with pytest.raises(PolicyUnavailable, match="grasp@2.*not a 'grasp' one"):
        resolver.for_mode("assist-manual")
