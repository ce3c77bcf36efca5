"""Alembic environment: runs migrations with Tandem's engine settings.

The URL comes from ``config.attributes`` (set by :mod:`storage.db.migrate`), from
``-x url=...`` on the alembic command line, or from ``sqlalchemy.url`` in an ini file.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from logging.config import fileConfig
from typing import Any

from alembic import context
from sqlalchemy import Connection, text
from sqlalchemy.pool import NullPool

from storage.db.engine import SQLITE_BEGIN_OPTION, create_database_engine
from storage.db.migrate import URL_ATTRIBUTE
from storage.db.models import Base
from storage.db.types import JSONDocument, UTCDateTime

config = context.config
if config.config_file_name is not None:  # the alembic CLI with alembic.ini
    fileConfig(config.config_file_name, disable_existing_loggers=False)
target_metadata = Base.metadata

# Any constant works; it only has to be the same for every Tandem process.
PG_MIGRATION_LOCK_KEY = 0x7A4D_DB01


def database_url() -> str:
    url = (
        config.attributes.get(URL_ATTRIBUTE)
        or context.get_x_argument(as_dictionary=True).get("url")
        or config.get_main_option("sqlalchemy.url")
    )
    if not url:
        raise RuntimeError("no database URL: use `tandem db upgrade --url URL` or -x url=URL")
    return str(url)


def render_item(type_: str, obj: Any, autogen_context: Any) -> str | bool:
    # Revision files must not depend on storage's Python types (they are frozen history), so
    # the UTC decorator is written out as the plain column type it stores.
    if type_ == "type" and isinstance(obj, UTCDateTime):
        return "sa.DateTime(timezone=True)"
    if type_ == "type" and isinstance(obj, JSONDocument):
        autogen_context.imports.add("from sqlalchemy.dialects import postgresql")
        return 'sa.JSON().with_variant(postgresql.JSONB(), "postgresql")'
    return False


def configure(**kwargs: Any) -> None:
    context.configure(
        target_metadata=target_metadata,
        compare_type=True,
        render_item=render_item,
        **kwargs,
    )


def run_offline() -> None:
    url = database_url()
    configure(url=url, literal_binds=True, render_as_batch=url.startswith("sqlite"))
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        run_on(connection)
        return
    engine = create_database_engine(database_url(), poolclass=NullPool)
    try:
        with engine.connect() as fresh:
            run_on(fresh.execution_options(**{SQLITE_BEGIN_OPTION: "IMMEDIATE"}))
    finally:
        engine.dispose()


def run_on(connection: Connection) -> None:
    sqlite = connection.dialect.name == "sqlite"
    # SQLite ALTER TABLE is limited: batch mode rebuilds tables instead. Tandem's SQLite engine
    # issues BEGIN itself, which makes SQLite DDL transactional: the whole upgrade commits or
    # rolls back as one, as on PostgreSQL (alembic assumes otherwise for SQLite by default).
    configure(connection=connection, render_as_batch=sqlite, transactional_ddl=True)
    keys_off = sqlite_foreign_keys_off(connection) if sqlite else nullcontext()
    with keys_off, context.begin_transaction():
        if connection.dialect.name == "postgresql":
            # Two servers starting at once must not both run the same migration.
            connection.execute(
                text("SELECT pg_advisory_xact_lock(:key)"), {"key": PG_MIGRATION_LOCK_KEY}
            )
        context.run_migrations()
        if sqlite:
            violations = connection.exec_driver_sql("PRAGMA foreign_key_check").fetchall()
            if violations:
                raise RuntimeError(f"migration left dangling foreign keys: {violations[:5]}")


@contextmanager
def sqlite_foreign_keys_off(connection: Connection) -> Iterator[None]:
    # A batch migration copies a table, drops the original and renames the copy; with foreign
    # keys on, the drop would cascade into child tables. The pragma is ignored inside a
    # transaction, so it goes straight to the driver before alembic begins one.
    raw = connection.connection.driver_connection
    raw.execute("PRAGMA foreign_keys = OFF")
    try:
        yield
    finally:
        raw.execute("PRAGMA foreign_keys = ON")


if context.is_offline_mode():
    run_offline()
else:
    run_online()
