import uuid
from pathlib import Path

import pytest
from sqlalchemy import text
from sqlalchemy.exc import IntegrityError

from storage.db import create_database_engine, normalize_database_url, resolve_database_url
from storage.db.engine import SQLITE_FILENAME, sqlite_url_for
from storage.errors import DatabaseConfigError


def test_data_dir_default_is_a_sqlite_file_inside_it(tmp_path: Path) -> None:
    url = resolve_database_url(None, tmp_path / "data")
    assert url == f"sqlite+pysqlite:///{tmp_path / 'data' / SQLITE_FILENAME}"
    assert sqlite_url_for(tmp_path / "data") == url


def test_an_explicit_url_wins_over_the_data_dir(tmp_path: Path) -> None:
    url = resolve_database_url("postgresql://u:p%40ss@db.example:5433/tandem", tmp_path)
    assert url == "postgresql+psycopg://u:p%40ss@db.example:5433/tandem"


@pytest.mark.parametrize(
    ("given", "expected"),
    [
        ("postgres://u@h/db", "postgresql+psycopg://u@h/db"),
        ("postgresql+psycopg2://u@h/db", "postgresql+psycopg://u@h/db"),
        ("sqlite:///relative.db", "sqlite+pysqlite:///relative.db"),
    ],
)
def test_urls_are_normalised_to_the_drivers_we_ship(given: str, expected: str) -> None:
    assert normalize_database_url(given) == expected


@pytest.mark.parametrize("bad", ["", "mysql://u@h/db", "sqlite://", "sqlite:///:memory:", "::"])
def test_unusable_urls_are_refused(bad: str) -> None:
    with pytest.raises(DatabaseConfigError):
        normalize_database_url(bad)


def test_neither_url_nor_data_dir_is_refused() -> None:
    with pytest.raises(DatabaseConfigError, match="data directory"):
        resolve_database_url(None, None)


def test_every_sqlite_connection_gets_wal_full_sync_and_foreign_keys(tmp_path: Path) -> None:
    engine = create_database_engine(sqlite_url_for(tmp_path / "nested" / "dir"))
    try:
        connections = [engine.connect() for _ in range(3)]  # three distinct pooled connections
        for connection in connections:
            pragmas = {
                name: connection.exec_driver_sql(f"PRAGMA {name}").scalar()
                for name in ("journal_mode", "synchronous", "foreign_keys", "busy_timeout")
            }
            assert pragmas["journal_mode"] == "wal"
            assert pragmas["synchronous"] == 2  # FULL: fsync on every commit
            assert pragmas["foreign_keys"] == 1
            assert pragmas["busy_timeout"] >= 1000
        for connection in connections:
            connection.close()
    finally:
        engine.dispose()
    assert (tmp_path / "nested" / "dir" / SQLITE_FILENAME).exists()


def test_foreign_keys_are_enforced(migrated_database_url: str) -> None:
    engine = create_database_engine(migrated_database_url)
    try:
        with pytest.raises(IntegrityError), engine.begin() as connection:
            connection.execute(
                text(
                    "INSERT INTO episodes (id, session_id, index_in_session, task, robot, mode,"
                    " reset_options, status, step_count, started_at, extra) VALUES (:id, :sid,"
                    " 0, 't', 'r', 'm', '{}', 'running', 0, CURRENT_TIMESTAMP, '{}')"
                ),
                {"id": uuid.uuid4().hex, "sid": uuid.uuid4().hex},
            )
    finally:
        engine.dispose()


def test_savepoints_work_on_sqlite(tmp_path: Path) -> None:
    # pysqlite's own transaction handling breaks SAVEPOINT; the engine takes it over.
    engine = create_database_engine(sqlite_url_for(tmp_path))
    try:
        with engine.begin() as connection:
            connection.exec_driver_sql("CREATE TABLE t (x INTEGER)")
        with engine.begin() as connection:
            connection.exec_driver_sql("INSERT INTO t VALUES (1)")
            nested = connection.begin_nested()
            connection.exec_driver_sql("INSERT INTO t VALUES (2)")
            nested.rollback()
            connection.exec_driver_sql("INSERT INTO t VALUES (3)")
        with engine.connect() as connection:
            assert [row[0] for row in connection.exec_driver_sql("SELECT x FROM t ORDER BY x")] == [
                1,
                3,
            ]
    finally:
        engine.dispose()


def test_sqlite_ddl_is_transactional(tmp_path: Path) -> None:
    engine = create_database_engine(sqlite_url_for(tmp_path))
    try:
        with pytest.raises(RuntimeError), engine.begin() as connection:
            connection.exec_driver_sql("CREATE TABLE t (x INTEGER)")
            raise RuntimeError("abort")
        with engine.connect() as connection:
            tables = connection.exec_driver_sql("SELECT name FROM sqlite_master").fetchall()
        assert tables == []
    finally:
        engine.dispose()
