"""A server that cannot use its database or write its object store refuses to start, naming
the URL (password hidden) and the error."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.errors import ServerError
from server.launcher import ServerProcess, free_port


def _refusal(tmp_path: Path, env: dict[str, str]) -> str:
    server = ServerProcess(tmp_path / "data", env, startup_timeout_s=90)
    with pytest.raises(ServerError) as refused:
        server.start()
    server.stop()
    assert server.process is not None and server.process.returncode not in (None, 0)
    return str(refused.value)


def test_an_unreachable_database_is_named_without_its_password(tmp_path: Path) -> None:
    url = f"postgresql://tandem:hunter2@127.0.0.1:{free_port()}/tandem"
    text = _refusal(tmp_path, {"TANDEM_DATABASE_URL": url})
    assert "cannot use the database postgresql://tandem:***@127.0.0.1" in text
    assert "Connection refused" in text and "hunter2" not in text


def test_an_object_store_it_cannot_write_is_named(tmp_path: Path) -> None:
    store = f"s3://tandem?endpoint_url=http://127.0.0.1:{free_port()}"
    text = _refusal(tmp_path, {"TANDEM_OBJECT_STORE_URL": store, "AWS_ACCESS_KEY_ID": "x",
                               "AWS_SECRET_ACCESS_KEY": "y", "AWS_MAX_ATTEMPTS": "1"})
    assert f"cannot write the object store {store}" in text


def test_a_store_directory_that_cannot_be_made_is_named(tmp_path: Path) -> None:
    # A regular file where the store's directory should be: unwritable for root too.
    store = tmp_path / "not-a-directory"
    store.write_text("x")
    text = _refusal(tmp_path, {"TANDEM_OBJECT_STORE_URL": str(store)})
    assert f"cannot write the object store {store}" in text
