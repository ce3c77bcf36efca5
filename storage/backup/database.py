"""Dumping and restoring the index database with its engine's own tools.

PostgreSQL goes through ``pg_dump``/``pg_restore`` (custom format, ``--no-owner`` so a backup
restores into a database owned by another role). The password never appears on a command line,
where ``ps`` would show it: it travels in ``PGPASSWORD``. SQLite uses the online backup API, which
copies a consistent snapshot even while a server writes.
"""

from __future__ import annotations

import glob
import os
import shutil
import sqlite3
import subprocess
from pathlib import Path

from sqlalchemy import make_url
from sqlalchemy.engine import URL

from storage.backup.errors import BackupError

POSTGRES_DUMP = "database.pgdump"
SQLITE_DUMP = "database.sqlite"


def _tool(name: str) -> str:
    """``pg_dump``/``pg_restore`` from PATH, else Debian's versioned directories (newest)."""
    found = shutil.which(name)
    if found:
        return found
    candidates = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"),
                        key=lambda p: int(Path(p).parts[-3]))
    if not candidates:
        raise BackupError(f"{name} is not installed (Debian: apt-get install postgresql-client)")
    return candidates[-1]


def _libpq(url: URL) -> tuple[list[str], dict[str, str]]:
    """Connection arguments for the libpq tools, and the environment carrying the password."""
    args = ["--host", url.host or "localhost", "--port", str(url.port or 5432),
            "--dbname", url.database or "postgres"]
    if url.username:
        args += ["--username", url.username]
    env = {**os.environ}
    if url.password is not None:
        env["PGPASSWORD"] = str(url.password)
    return args, env


def _run(argv: list[str], env: dict[str, str], what: str) -> None:
    result = subprocess.run(argv, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise BackupError(f"{what} failed ({Path(argv[0]).name} exit {result.returncode}): "
                          f"{result.stderr.strip()[-2000:]}")


def _sqlite_path(url: URL) -> Path:
    if not url.database or url.database == ":memory:":
        raise BackupError("an in-memory SQLite database cannot be backed up")
    return Path(url.database)


def dump_database(database_url: str, directory: Path) -> Path:
    """Write the database into ``directory``; returns the dump file."""
    url = make_url(database_url)
    backend = url.get_backend_name()
    if backend == "postgresql":
        target = directory / POSTGRES_DUMP
        args, env = _libpq(url)
        _run([_tool("pg_dump"), "--format", "custom", "--no-owner", "--file", str(target), *args],
             env, f"dumping {url.render_as_string(hide_password=True)}")
        return target
    if backend == "sqlite":
        source_path = _sqlite_path(url)
        if not source_path.exists():
            raise BackupError(f"no SQLite database at {source_path}")
        target = directory / SQLITE_DUMP
        with sqlite3.connect(source_path) as source, sqlite3.connect(target) as copy:
            source.backup(copy)
        return target
    raise BackupError(f"cannot back up a {backend} database (PostgreSQL or SQLite)")


def restore_database(database_url: str, directory: Path) -> None:
    """Replace the database's contents with the dump in ``directory`` (tables it holds are
    dropped and recreated; the database itself must exist, as a fresh deployment creates it)."""
    url = make_url(database_url)
    backend = url.get_backend_name()
    if backend == "postgresql":
        dump = directory / POSTGRES_DUMP
        if not dump.exists():
            raise BackupError(f"{directory} holds no PostgreSQL dump ({POSTGRES_DUMP})")
        args, env = _libpq(url)
        _run([_tool("pg_restore"), "--clean", "--if-exists", "--no-owner", "--exit-on-error",
              *args, str(dump)], env, f"restoring into {url.render_as_string(hide_password=True)}")
        return
    if backend == "sqlite":
        dump = directory / SQLITE_DUMP
        if not dump.exists():
            raise BackupError(f"{directory} holds no SQLite dump ({SQLITE_DUMP})")
        target = _sqlite_path(url)
        target.parent.mkdir(parents=True, exist_ok=True)
        with sqlite3.connect(dump) as source, sqlite3.connect(target) as restored:
            source.backup(restored)
        return
    raise BackupError(f"cannot restore a {backend} database (PostgreSQL or SQLite)")
