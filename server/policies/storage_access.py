"""The database and object store the server uses, opened from a command (train, policies,
collect): the same ``TANDEM_*`` settings unless a URL is given, schema upgraded first (so a
fresh data directory works)."""

from __future__ import annotations

from storage.db import Database
from storage.db.migrate import upgrade_database
from storage.objectstore import ObjectStore, open_object_store


def open_server_storage(database_url: str | None = None, object_store_url: str | None = None
                        ) -> tuple[Database, ObjectStore]:
    """(database, object store) of the server's settings, each overridable by URL."""
    from server.settings import TandemSettings

    overrides = {k: v for k, v in (("database_url", database_url),
                                   ("object_store_url", object_store_url)) if v}
    settings = TandemSettings(**overrides)  # type: ignore[arg-type]
    assert settings.database_url is not None and settings.object_store_url is not None
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    upgrade_database(settings.database_url)
    return Database.open(settings.database_url), open_object_store(settings.object_store_url)
