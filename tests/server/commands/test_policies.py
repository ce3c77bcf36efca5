"""`tandem policies list`: shipped fallback rows, registered versions, what runs now."""

from __future__ import annotations

import json
from pathlib import Path

from policies.checkpoints import default_checkpoint_path
from server.cli import main as tandem
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint, shipped_label


def test_list_shows_the_shipped_fallback_until_a_version_is_registered(tmp_path: Path,
                                                                      capsys) -> None:
    url = f"sqlite:///{tmp_path / 'tandem.db'}"
    assert tandem(["policies", "list", "--json", "--database-url", url]) == 0
    rows = json.loads(capsys.readouterr().out)
    shipped = {k: shipped_label(k, default_checkpoint_path(k)) for k in ("grasp", "switcher")}
    assert [(r["label"], r["current"]) for r in rows] == [(shipped["grasp"], True),
                                                          (shipped["switcher"], True)]
    database, store = open_server_storage(url, str(tmp_path / "store"))
    try:
        register_checkpoint(database, store, "switcher", default_checkpoint_path("switcher"),
                            {"table_iii": {"default": {"abs_frame_error": 1.8}}}, promote=True)
    finally:
        database.close()
    assert tandem(["policies", "list", "--database-url", url]) == 0
    table = capsys.readouterr().out
    assert "* switcher@1" in table and f"  {shipped['switcher']}" in table
    assert f"* {shipped['grasp']}" in table
    assert "held-out abs frame error 1.80" in table
