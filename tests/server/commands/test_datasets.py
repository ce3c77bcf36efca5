"""`tandem datasets freeze|list|show` on recorded autonomy episodes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from server.cli import main as tandem
from tests.storage.autonomy_recordings import Plan, Storage


def test_freeze_list_and_show(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    storage = Storage(tmp_path)
    storage.record(Plan(operator="ann"), Plan(status="failed", operator="bob"))
    assert tandem(["datasets", "freeze", "--name", "r1", *storage.args()]) == 0
    out = capsys.readouterr().out
    assert "[datasets] recordings read 2/2: 2 episodes in" in out  # progress
    assert "frozen dataset r1" in out and "1 whole, 1 for their corrections" in out
    assert "steps by source: human:correction 24, policy:task 35" in out

    assert tandem(["datasets", "freeze", "--name", "r1-again", "--json", *storage.args()]) == 0
    again = json.loads(capsys.readouterr().out)
    assert not again["created"] and again["name"] == "r1"  # the same data: the same version
    assert tandem(["datasets", "freeze", "--operators", "bob", "--json", *storage.args()]) == 0
    bob = json.loads(capsys.readouterr().out)
    assert bob["created"] and bob["episodes"] == 1 and bob["filter"]["operators"] == ["bob"]

    assert tandem(["datasets", "list", *storage.args()]) == 0
    listing = capsys.readouterr().out
    assert "r1 " in listing and bob["name"] in listing and "(2 versions)" in listing
    assert tandem(["datasets", "show", again["content_hash"][:8], *storage.args()]) == 0
    shown = capsys.readouterr().out
    assert f"hash {again['content_hash']}" in shown and "correction" in shown
    assert tandem(["datasets", "show", "nope", *storage.args()]) == 1
    assert "no dataset named 'nope'" in capsys.readouterr().err


def test_freeze_refuses_a_bad_filter_field(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    storage = Storage(tmp_path)
    assert tandem(["datasets", "freeze", "--where", "colour=blue", *storage.args()]) == 1
    assert "unknown filter field(s) colour" in capsys.readouterr().err
