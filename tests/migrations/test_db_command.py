"""``tandem db upgrade`` / ``tandem db current`` through the real command-line parser."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.cli import main
from storage.db import current_revision, head_revision
from storage.db.engine import SQLITE_FILENAME, sqlite_url_for


def test_upgrade_and_current_with_url(
    database_url: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["db", "current", "--url", database_url]) == 0
    assert "no revision" in capsys.readouterr().out
    assert main(["db", "upgrade", "--url", database_url]) == 0
    assert f"-> {head_revision()}" in capsys.readouterr().out
    assert main(["db", "upgrade", "--url", database_url]) == 0
    assert "already at" in capsys.readouterr().out
    assert main(["db", "current", "--url", database_url]) == 0
    assert "up to date" in capsys.readouterr().out
    assert current_revision(database_url) == head_revision()


def test_default_is_the_data_dir_sqlite(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.delenv("TANDEM_DATABASE_URL", raising=False)
    monkeypatch.setenv("TANDEM_DATA_DIR", str(tmp_path / "data"))
    assert main(["db", "upgrade"]) == 0
    assert (tmp_path / "data" / SQLITE_FILENAME).exists()
    assert current_revision(sqlite_url_for(tmp_path / "data")) == head_revision()
    assert main(["db", "upgrade", "--data-dir", str(tmp_path / "other")]) == 0
    assert (tmp_path / "other" / SQLITE_FILENAME).exists()
    capsys.readouterr()


def test_a_bad_url_fails_with_a_message(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["db", "upgrade", "--url", "mysql://x@localhost/y"]) == 1
    assert "unsupported database" in capsys.readouterr().err
