"""Engines for the embedded SQLite default and for PostgreSQL.

SQLite settings are applied on *every* new connection (pragmas are per connection):
WAL (readers never block the writer), ``foreign_keys=ON`` (SQLite's default is off),
``synchronous=FULL`` (a commit is on disk when it returns: the index must survive a power cut as
well as the recordings do) and a busy timeout so concurrent writers queue instead of failing.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import URL, make_url
from sqlalchemy.exc import ArgumentError

from storage.errors import DatabaseConfigError

SQLITE_FILENAME = "tandem.db"  # the name server.settings also defaults to
SQLITE_BUSY_TIMEOUT_MS = 10_000  # how long a writer waits for another writer's lock
# Execution option that picks how a SQLite transaction begins: "IMMEDIATE" takes the write lock
# up front (writers queue on the busy timeout instead of failing on lock upgrade), "DEFERRED"
# suits read-only transactions. See Database.transaction / Database.read.
SQLITE_BEGIN_OPTION = "tandem_sqlite_begin"
_SQLITE_BEGIN_MODES = frozenset({"DEFERRED", "IMMEDIATE", "EXCLUSIVE"})


def sqlite_url_for(data_dir: Path | str) -> str:
    """The URL of the embedded database file inside ``data_dir``."""
    path = Path(data_dir).expanduser().resolve() / SQLITE_FILENAME
    return URL.create("sqlite+pysqlite", database=str(path)).render_as_string()


def resolve_database_url(database_url: str | None, data_dir: Path | str | None) -> str:
    """``database_url`` if given, else the embedded SQLite file in ``data_dir``."""
    if database_url:
        return normalize_database_url(database_url)
    if data_dir is None:
        raise DatabaseConfigError("give either a database URL or a data directory")
    return sqlite_url_for(data_dir)


def normalize_database_url(database_url: str) -> str:
    """Validate the URL and pick our drivers: ``postgresql://`` means psycopg 3, not psycopg2."""
    url = _parse(database_url)
    backend = url.get_backend_name()
    if backend in ("postgresql", "postgres"):  # "postgres://": the Heroku-style scheme
        # psycopg 3 is the driver we ship; SQLAlchemy 2.0 would otherwise pick psycopg2.
        url = url.set(drivername="postgresql+psycopg")
    elif backend == "sqlite":
        if url.database in (None, "", ":memory:"):
            raise DatabaseConfigError(
                "an in-memory SQLite database loses everything on exit; give a file path"
            )
        url = url.set(drivername="sqlite+pysqlite")
    else:
        raise DatabaseConfigError(
            f"unsupported database {backend!r}: Tandem runs on sqlite or postgresql"
        )
    return url.render_as_string(hide_password=False)


def create_database_engine(database_url: str, **engine_options: Any) -> Engine:
    """An engine for ``database_url`` with Tandem's connection settings applied.

    Extra keyword arguments go to :func:`sqlalchemy.create_engine` (``poolclass``, ``echo``).
    """
    url = make_url(normalize_database_url(database_url))
    if url.get_backend_name() == "sqlite":
        return _sqlite_engine(url, engine_options)
    engine_options.setdefault("pool_pre_ping", True)  # survive a PostgreSQL restart
    return create_engine(url, **engine_options)


def _parse(database_url: str) -> URL:
    if not isinstance(database_url, str) or not database_url.strip():
        raise DatabaseConfigError("database URL is empty")
    try:
        return make_url(database_url)
    except ArgumentError as exc:
        raise DatabaseConfigError(f"not a database URL: {database_url!r} ({exc})") from None


def _sqlite_engine(url: URL, engine_options: dict[str, Any]) -> Engine:
    assert url.database is not None  # normalize_database_url refuses in-memory databases
    Path(url.database).parent.mkdir(parents=True, exist_ok=True)
    connect_args = dict(engine_options.pop("connect_args", {}))
    # The pool hands a connection to one thread at a time; the server uses a thread pool.
    connect_args.setdefault("check_same_thread", False)
    engine = create_engine(url, connect_args=connect_args, **engine_options)
    event.listen(engine, "connect", _configure_sqlite_connection)
    event.listen(engine, "begin", _begin_sqlite_transaction)
    return engine


def _configure_sqlite_connection(dbapi_connection: Any, _record: Any) -> None:
    # isolation_level=None stops pysqlite from issuing its own BEGIN lazily before DML only
    # (which breaks SAVEPOINT and makes DDL non-transactional); _begin_sqlite_transaction
    # emits BEGIN itself. This is the recipe from SQLAlchemy's pysqlite documentation.
    dbapi_connection.isolation_level = None
    cursor = dbapi_connection.cursor()
    try:
        cursor.execute(f"PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS}")
        cursor.execute("PRAGMA journal_mode = WAL")
        cursor.execute("PRAGMA synchronous = FULL")
        cursor.execute("PRAGMA foreign_keys = ON")
    finally:
        cursor.close()


def _begin_sqlite_transaction(connection: Any) -> None:
    mode = str(connection.get_execution_options().get(SQLITE_BEGIN_OPTION, "DEFERRED")).upper()
    if mode not in _SQLITE_BEGIN_MODES:
        raise DatabaseConfigError(
            f"{SQLITE_BEGIN_OPTION} must be one of {sorted(_SQLITE_BEGIN_MODES)}"
        )
    connection.exec_driver_sql(f"BEGIN {mode}")
