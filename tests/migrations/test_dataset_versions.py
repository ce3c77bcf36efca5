"""Revision 0010: `datasets` gains a version's content hash (unique), task, robot, sizes, step
counts by source and manifest; the downgrade drops them and keeps the datasets."""

from __future__ import annotations

import uuid

import pytest

from storage.db import downgrade_database, upgrade_database
from tests.migrations.schema import columns, execute

NEW = {"content_hash", "task", "robot", "episode_count", "step_count", "steps_by_source",
       "manifest"}


def _dataset(url: str, name: str, **fields: object) -> None:
    key = uuid.uuid4().hex if url.startswith("sqlite") else str(uuid.uuid4())
    named = "".join(f", {n}" for n in fields)
    values = "".join(f", :{n}" for n in fields)
    execute(url, f"INSERT INTO datasets (id, name, created_at{named}) VALUES (:id, :name, "
                  f"'2026-01-01 00:00:00'{values})", id=key, name=name, **fields)


def test_0010_adds_the_version_columns_and_back(database_url: str) -> None:
    upgrade_database(database_url, "0009")
    _dataset(database_url, "plain")
    assert NEW.isdisjoint(columns(database_url, "datasets"))

    assert upgrade_database(database_url, "0010") == "0010"
    assert NEW <= columns(database_url, "datasets")
    _dataset(database_url, "v1", content_hash="ab" * 32, task="pick_place", step_count=3,
             episode_count=1)
    with pytest.raises(Exception, match="(?i)unique|duplicate"):
        _dataset(database_url, "v1-again", content_hash="ab" * 32)
    rows = execute(database_url, "SELECT name, content_hash, step_count FROM datasets ORDER BY "
                                  "name")
    assert rows == [("plain", None, None), ("v1", "ab" * 32, 3)]

    downgrade_database(database_url, "0009")
    assert NEW.isdisjoint(columns(database_url, "datasets"))
    assert [r[0] for r in execute(database_url, "SELECT name FROM datasets ORDER BY name")] == [
        "plain", "v1"]
