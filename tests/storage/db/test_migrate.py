import pytest

from storage.db import (
    current_revision,
    downgrade_database,
    head_revision,
    require_current_schema,
    upgrade_database,
)
from storage.errors import DatabaseConfigError, MigrationError


def test_upgrade_is_idempotent_and_reaches_head(database_url: str) -> None:
    assert current_revision(database_url) is None
    with pytest.raises(MigrationError, match="tandem db upgrade"):
        require_current_schema(database_url)
    assert upgrade_database(database_url) == head_revision()
    assert upgrade_database(database_url) == head_revision()  # at every server start: no-op
    require_current_schema(database_url)
    assert downgrade_database(database_url, "base") is None


def test_an_unknown_revision_is_a_migration_error(database_url: str) -> None:
    with pytest.raises(MigrationError):
        upgrade_database(database_url, "does-not-exist")


def test_a_bad_url_is_a_config_error() -> None:
    with pytest.raises(DatabaseConfigError):
        upgrade_database("mysql://nobody@localhost/x")


def test_an_unreachable_server_is_a_migration_error() -> None:
    # Port 1 on loopback: nothing listens, the connection is refused at once.
    with pytest.raises(MigrationError):
        current_revision("postgresql://nobody@127.0.0.1:1/tandem?connect_timeout=2")
