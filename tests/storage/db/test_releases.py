"""The promoted version per policy kind: promote, refuse (figures kept), pin, unpin, roll back."""

from __future__ import annotations

import pytest

from storage.db import Database, register_policy_version
from storage.db.releases import (
    list_release_events,
    pin_version,
    promote_version,
    promoted_version,
    record_refusal,
    rollback,
    unpin,
)
from storage.errors import InvalidStateError, InvalidValueError

KIND = "task_pick_place"


def _versions(database: Database, n: int) -> list[str]:
    with database.transaction() as tx:
        return [str(register_policy_version(tx, kind=KIND, checkpoint_key=f"k/{i}.pt").id)
                for i in range(n)]


def _promoted(database: Database) -> str | None:
    with database.read() as tx:
        row = promoted_version(tx, KIND)
        return None if row is None else str(row.id)


def test_promote_refuse_and_the_history(database: Database) -> None:
    v1, v2 = _versions(database, 2)
    assert _promoted(database) is None  # nothing promoted: the shipped checkpoint
    with database.transaction() as tx:
        promote_version(tx, KIND, v1, actor="gate", figures={"candidate": {"success": 0.5}})
    with database.transaction() as tx:
        record_refusal(tx, KIND, v2, actor="gate", reason="regression",
                       figures={"candidate": {"success": 0.2}, "incumbent": {"success": 0.5}})
    assert _promoted(database) == v1
    with database.read() as tx:
        events = list_release_events(tx, kind=KIND)
        assert [e.action for e in events] == ["refused", "promoted"]
        assert events[0].figures["incumbent"] == {"success": 0.5}
        assert str(events[0].previous_version_id) == v1
    with database.transaction() as tx, pytest.raises(InvalidValueError):
        promote_version(tx, "grasp", v1, actor="x")  # a version of another kind


def test_pin_blocks_promotion_until_unpinned(database: Database) -> None:
    v1, v2 = _versions(database, 2)
    with database.transaction() as tx:
        pin_version(tx, KIND, v1, actor="alice")
    with database.transaction() as tx, pytest.raises(InvalidStateError, match="pinned"):
        promote_version(tx, KIND, v2, actor="gate")
    assert _promoted(database) == v1
    with database.transaction() as tx:
        unpin(tx, KIND, actor="alice")
    with database.transaction() as tx:
        promote_version(tx, KIND, v2, actor="gate")
    assert _promoted(database) == v2
    with database.transaction() as tx, pytest.raises(InvalidStateError):
        unpin(tx, KIND, actor="alice")


def test_rollback_walks_back_through_the_promotions(database: Database) -> None:
    v1, v2, v3 = _versions(database, 3)
    for version in (v1, v2, v3):
        with database.transaction() as tx:
            promote_version(tx, KIND, version, actor="gate")
    with database.transaction() as tx:
        rollback(tx, KIND, actor="alice")
    assert _promoted(database) == v2
    with database.transaction() as tx:
        rollback(tx, KIND, actor="alice")
    assert _promoted(database) == v1  # two rollbacks: two promotions back, no flip-flop
    with database.transaction() as tx:
        rollback(tx, KIND, actor="alice")
    assert _promoted(database) is None  # back to the shipped checkpoint
    with database.transaction() as tx, pytest.raises(InvalidStateError, match="no earlier"):
        rollback(tx, KIND, actor="alice")
    with database.transaction() as tx:
        rollback(tx, KIND, v3, actor="alice")
    assert _promoted(database) == v3
