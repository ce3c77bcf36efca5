"""Schema upgrades: the programmatic face of the alembic scripts in ``migrations/``.

The server calls :func:`upgrade_database` on start; ``tandem db upgrade`` calls it from the
command line. Nothing here needs an ``alembic.ini``: the config is built in code, and the
database URL travels in ``Config.attributes`` (a URL in the ini's ``sqlalchemy.url`` would be
mangled by configparser's ``%`` interpolation when the password is percent-encoded).
"""

from __future__ import annotations

from pathlib import Path

from alembic import command
from alembic.config import Config
from alembic.runtime.migration import MigrationContext
from alembic.script import ScriptDirectory
from alembic.util.exc import CommandError
from sqlalchemy.exc import SQLAlchemyError

from storage.db.engine import create_database_engine, normalize_database_url
from storage.errors import MigrationError

# ``migrations`` is a top-level package beside ``storage`` (in the source tree and when
# installed); its location is computed, not imported, so storage never imports migrations.
MIGRATIONS_DIR = Path(__file__).resolve().parents[2] / "migrations"
URL_ATTRIBUTE = "tandem_database_url"


def alembic_config(database_url: str | None = None) -> Config:
    """An alembic ``Config`` for Tandem's migrations, bound to ``database_url`` if given."""
    if not (MIGRATIONS_DIR / "env.py").is_file():
        raise MigrationError(f"alembic scripts not found at {MIGRATIONS_DIR}")
    config = Config()
    config.set_main_option("script_location", str(MIGRATIONS_DIR))
    if database_url is not None:
        config.attributes[URL_ATTRIBUTE] = normalize_database_url(database_url)
    return config


def head_revision() -> str:
    """The revision the code's models correspond to (the single head)."""
    heads = ScriptDirectory.from_config(alembic_config()).get_heads()
    if len(heads) != 1:
        raise MigrationError(f"expected exactly one migration head, found {sorted(heads)}")
    return heads[0]


def upgrade_database(database_url: str, revision: str = "head") -> str | None:
    """Upgrade the schema at ``database_url`` to ``revision``; returns the revision reached.

    Safe to call at every start: at head it does nothing. On PostgreSQL concurrent callers
    serialise on an advisory lock; on SQLite on the write lock.
    """
    _run(command.upgrade, database_url, revision)
    return current_revision(database_url)


def downgrade_database(database_url: str, revision: str) -> str | None:
    """Downgrade the schema at ``database_url`` to ``revision`` (``"base"`` drops everything)."""
    _run(command.downgrade, database_url, revision)
    return current_revision(database_url)


def current_revision(database_url: str) -> str | None:
    """The revision the database is at, or ``None`` for a database never upgraded."""
    engine = create_database_engine(database_url)
    try:
        with engine.connect() as connection:
            return MigrationContext.configure(connection).get_current_revision()
    except SQLAlchemyError as exc:
        raise MigrationError(f"cannot read the schema revision: {exc}") from exc
    finally:
        engine.dispose()


def require_current_schema(database_url: str) -> None:
    """Raise :class:`MigrationError` unless the database is at the head revision."""
    current, head = current_revision(database_url), head_revision()
    if current != head:
        raise MigrationError(
            f"database schema is at {current or 'no revision'}, the code needs {head}: "
            "run `tandem db upgrade`"
        )


def _run(operation: object, database_url: str, revision: str) -> None:
    config = alembic_config(database_url)
    try:
        operation(config, revision)  # type: ignore[operator]
    except CommandError as exc:
        raise MigrationError(str(exc)) from exc
    except SQLAlchemyError as exc:
        raise MigrationError(f"migration to {revision} failed: {exc}") from exc
