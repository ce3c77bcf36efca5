"""`tandem retraining schedule|request|jobs|show|cancel` on the server's database."""

from __future__ import annotations

import json
from pathlib import Path

from server.cli import main as tandem


def test_schedule_request_list_show_and_cancel(tmp_path: Path, capsys) -> None:
    db = ["--database-url", f"sqlite:///{tmp_path / 'tandem.db'}"]
    assert tandem(["retraining", "schedule", "--task", "pick_place", "--corrective-episodes",
                   "20", "--cron", "0 3 * * 1", *db]) == 0
    assert json.loads(capsys.readouterr().out)["cron"] == "0 3 * * 1"
    assert tandem(["retraining", "schedule", "--task", "pick_place", "--cron", "0 25 * * *",
                   *db]) == 1
    assert "hour" in capsys.readouterr().err
    assert tandem(["retraining", "request", "--task", "pick_place", *db]) == 0
    job = json.loads(capsys.readouterr().out)
    assert job["status"] == "queued" and job["trigger"] == "request"
    assert tandem(["retraining", "request", "--task", "pick_place", *db]) == 1
    assert "already has a queued or running job" in capsys.readouterr().err
    assert tandem(["retraining", "jobs", *db]) == 0
    assert job["id"] in capsys.readouterr().out
    assert tandem(["retraining", "cancel", job["id"], *db]) == 0
    assert json.loads(capsys.readouterr().out)["status"] == "cancelled"
    assert tandem(["retraining", "show", job["id"], "--json", *db]) == 0
    assert json.loads(capsys.readouterr().out)["error"] == "cancelled while queued"
    assert tandem(["retraining", "show", "not-an-id", *db]) == 1
