"""A migrated SQLite database and a local object store in a temp dir (the server's defaults)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from server.policies.storage_access import open_server_storage
from storage.db import Database
from storage.objectstore import ObjectStore


@pytest.fixture
def storage(tmp_path: Path) -> Iterator[tuple[Database, ObjectStore]]:
    database, store = open_server_storage(f"sqlite:///{tmp_path / 'tandem.db'}",
                                          str(tmp_path / "store"))
    yield database, store
    database.close()
