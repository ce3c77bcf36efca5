"""``Database``: an engine plus the two kinds of transaction repositories run in.

Repositories (``storage.db.sessions``, ``storage.db.episodes``...) are plain functions that take
a `Transaction` first, as ``tx``; they flush but never commit, so the caller decides what one
atomic unit of work is::

    db = Database.open(url)
    with db.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="teleop")
        episode = create_episode(tx, session.id, seed=7)

Rows come back usable after the transaction ends (``expire_on_commit=False``); models have no
relationships, so a detached row never tries to lazy-load.

All calls block on I/O: an asyncio caller runs them in a worker thread.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from types import TracebackType
from typing import Any, Self, TypeAlias

from sqlalchemy import Engine, make_url
from sqlalchemy.orm import Session, sessionmaker

from storage.db.engine import SQLITE_BEGIN_OPTION, create_database_engine

#: A unit of work on the index: what `Database.transaction` and `Database.read` yield, and what
#: every repository function takes first. SQLAlchemy calls it a ``Session``; Tandem does not,
#: because its sessions are collection sessions (`CollectionSession`), and ``db`` names a
#: `Database`.
Transaction: TypeAlias = Session


class Database:
    """A connection pool to one Tandem database and its transaction factories."""

    def __init__(self, engine: Engine) -> None:
        self.engine = engine
        self._new_reader = sessionmaker(bind=engine, expire_on_commit=False)
        # On SQLite a writer takes the write lock at BEGIN, so two writers queue on the busy
        # timeout; a deferred transaction that upgrades to writing would fail with SQLITE_BUSY.
        writer = engine.execution_options(**{SQLITE_BEGIN_OPTION: "IMMEDIATE"})
        self._new_writer = sessionmaker(bind=writer, expire_on_commit=False)

    @classmethod
    def open(cls, database_url: str, **engine_options: Any) -> Database:
        """Connect to ``database_url`` (see :func:`storage.db.engine.create_database_engine`)."""
        return cls(create_database_engine(database_url, **engine_options))

    @property
    def url(self) -> str:
        """The database URL with any password masked (safe to log)."""
        return make_url(self.engine.url).render_as_string(hide_password=True)

    @property
    def dialect(self) -> str:
        return self.engine.dialect.name

    @contextmanager
    def transaction(self) -> Iterator[Transaction]:
        """A read-write transaction: committed when the block ends, rolled back if it raises."""
        with self._new_writer() as tx, tx.begin():
            yield tx

    @contextmanager
    def read(self) -> Iterator[Transaction]:
        """A read-only unit of work: its transaction is rolled back at the end.

        Closing (not ``rollback()``) ends it, so the rows read stay loaded and usable.
        """
        with self._new_reader() as tx:
            yield tx

    def close(self) -> None:
        """Close every pooled connection."""
        self.engine.dispose()

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self.close()
