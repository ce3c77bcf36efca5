"""The scheduler's database tests run on SQLite and on PostgreSQL (tests/fixtures/databases.py)."""

from tests.fixtures.databases import (  # noqa: F401  (fixtures)
    database,
    migrated_database_url,
    postgres_template,
    sqlite_template,
)
from tests.fixtures.postgres import postgres_server  # noqa: F401  (fixture)
