"""`tandem policies promote|pin|unpin|rollback|history`: what new episodes run, changed from
the command line, on the server's database."""

from __future__ import annotations

import json
from pathlib import Path

from policies.checkpoints import default_checkpoint_path
from server.cli import main as tandem
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint


def current(url: str, capsys) -> tuple[str, bool]:
    capsys.readouterr()  # what the commands before printed
    assert tandem(["policies", "list", "--kind", "switcher", "--json", "--database-url", url]) == 0
    row = next(r for r in json.loads(capsys.readouterr().out) if r["current"])
    return row["label"], row["pinned"]


def test_promote_pin_unpin_rollback_from_the_command_line(tmp_path: Path, capsys) -> None:
    url = f"sqlite:///{tmp_path / 'tandem.db'}"
    database, store = open_server_storage(url, str(tmp_path / "store"))
    try:
        for name in ("switcher", "switcher_ee_pose"):  # registered, not promoted
            register_checkpoint(database, store, "switcher", default_checkpoint_path(name))
    finally:
        database.close()
    assert current(url, capsys)[0].startswith("switcher@shipped")
    args = ["--database-url", url]
    assert tandem(["policies", "promote", "switcher", "1", *args]) == 0
    assert tandem(["policies", "promote", "switcher", "switcher@2", *args]) == 0
    assert current(url, capsys) == ("switcher@2", False)
    assert tandem(["policies", "pin", "switcher", *args]) == 0
    capsys.readouterr()
    assert tandem(["policies", "promote", "switcher", "1", *args]) == 1  # pinned: refused
    assert "pinned to switcher@2" in capsys.readouterr().err
    assert tandem(["policies", "rollback", "switcher", "--reason", "field reports", *args]) == 0
    assert current(url, capsys) == ("switcher@1", True)  # the pin stays, on the version
    assert tandem(["policies", "unpin", "switcher", *args]) == 0
    capsys.readouterr()
    assert tandem(["policies", "history", "--kind", "switcher", "--json", *args]) == 0
    history = json.loads(capsys.readouterr().out)
    assert [e["action"] for e in history] == ["unpinned", "rolled_back", "pinned", "promoted",
                                              "promoted"]
    assert history[1]["reason"] == "field reports" and history[1]["previous"] == "switcher@2"
