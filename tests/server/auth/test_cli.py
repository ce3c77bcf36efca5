"""`tandem keys create|list|revoke` on the server's database, no server running."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.auth.keyring import KeyRing, Verdict
from server.auth.secret import server_secret
from server.cli import main
from server.settings import TandemSettings
from storage.db import Database


@pytest.fixture()
def data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("TANDEM_DATA_DIR", str(tmp_path))
    monkeypatch.delenv("TANDEM_DATABASE_URL", raising=False)
    monkeypatch.delenv("TANDEM_SECRET", raising=False)
    return tmp_path


def ring(data_dir: Path) -> KeyRing:
    config = TandemSettings(data_dir=data_dir)
    assert config.database_url is not None
    return KeyRing(Database.open(config.database_url), server_secret(config))


def test_create_prints_the_key_once_list_never_revoke_ends_it(
        data_dir: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["keys", "create", "--role", "operator", "--name", "alice"]) == 0
    out, err = capsys.readouterr()
    key = out.strip()
    assert key.startswith("tandem_") and "shown only this once" in err and key not in err
    verified = ring(data_dir).verify(key)
    assert verified.principal is not None and verified.principal.name == "alice"

    assert main(["keys", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["name"], r["role"], r["revoked_at"]) for r in rows] == [("alice", "operator", None)]
    assert main(["keys", "list"]) == 0
    table = capsys.readouterr().out
    assert rows[0]["id"] in table and key not in table and key.split("_", 2)[2] not in table

    assert main(["keys", "revoke", rows[0]["id"]]) == 0
    assert "revoked key" in capsys.readouterr().out
    assert ring(data_dir).verify(key).verdict is Verdict.REVOKED
    assert main(["keys", "list", "--active", "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == []


def test_bad_input_is_a_message_and_exit_1(data_dir: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["keys", "revoke", "not-an-id"]) == 1
    assert "must be a UUID" in capsys.readouterr().err
    assert main(["keys", "revoke", "00000000-0000-4000-8000-000000000000"]) == 1
    assert "no api key" in capsys.readouterr().err
    assert main(["keys", "create", "--role", "admin", "--name", " "]) == 1
    assert "key name" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["keys", "create", "--role", "root", "--name", "x"])


def test_a_weak_secret_is_refused_here_too(data_dir: Path, monkeypatch: pytest.MonkeyPatch,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("TANDEM_SECRET", "changeme")
    assert main(["keys", "list"]) == 1
    assert "too weak" in capsys.readouterr().err
