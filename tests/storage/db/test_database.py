import threading

import pytest

from storage.db import Database, append_event, list_events, list_sessions
from tests.storage.db.helpers import new_session


def test_a_transaction_commits_when_the_block_ends(database: Database) -> None:
    with database.transaction() as tx:
        new_session(tx)
    with database.read() as tx:
        assert len(list_sessions(tx)) == 1


def test_a_transaction_rolls_back_when_the_block_raises(database: Database) -> None:
    with pytest.raises(RuntimeError), database.transaction() as tx:
        new_session(tx)
        raise RuntimeError("worker died")
    with database.read() as tx:
        assert list_sessions(tx) == []


def test_rows_stay_readable_after_the_transaction(database: Database) -> None:
    with database.transaction() as tx:
        session = new_session(tx, task="stack")
    assert session.task == "stack"  # expire_on_commit=False: no reload, no detached error
    assert session.id is not None


def test_read_discards_writes(database: Database) -> None:
    with database.read() as tx:
        new_session(tx)
        tx.flush()
    with database.read() as tx:
        assert list_sessions(tx) == []


def test_url_hides_the_password() -> None:
    database = Database.open("postgresql://tandem:s3cret@127.0.0.1:1/tandem")  # never connects
    try:
        assert "s3cret" not in database.url
        assert database.url == "postgresql+psycopg://tandem:***@127.0.0.1:1/tandem"
        assert database.dialect == "postgresql"
    finally:
        database.close()


def test_concurrent_writers_queue_instead_of_failing(database: Database) -> None:
    # Eight session workers writing events at once: SQLite must serialise them on its lock
    # (BEGIN IMMEDIATE + busy timeout), never raise "database is locked".
    with database.transaction() as tx:
        session_id = new_session(tx).id
    errors: list[BaseException] = []
    writes_per_thread = 15

    def writer(worker: int) -> None:
        try:
            for step in range(writes_per_thread):
                with database.transaction() as tx:
                    existing = len(list_events(tx, session_id=session_id))  # read, then write
                    append_event(
                        tx,
                        kind="marker",
                        session_id=session_id,
                        step=step,
                        payload={"worker": worker, "seen": existing},
                    )
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=writer, args=(n,)) for n in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    with database.read() as tx:
        assert len(list_events(tx, session_id=session_id)) == 8 * writes_per_thread
