"""A server that learns it was given up for dead ends its live sessions (their index rows say
interrupted already; collecting on would gather steps no row counts)."""

from __future__ import annotations

import time
from pathlib import Path

from sqlalchemy import update

from server.launcher import ServerProcess
from storage.db import Database, SessionServer, sqlite_url_for
from storage.db.types import utc_now
from tests.server.live_server import api_client, create_session


def test_a_reaped_server_ends_its_live_sessions(tmp_path: Path) -> None:
    server = ServerProcess(tmp_path / "data", {"TANDEM_LEASE_S": "6", "TANDEM_LEASE_RENEW_S": "1",
                                               "TANDEM_RECORD_POINTS": "0",
                                               "TANDEM_RETRAIN__SCHEDULER": "false"})
    with server.running():
        created = create_session(server, mode="teleop")
        database = Database.open(sqlite_url_for(server.data_dir))
        try:
            with database.transaction() as tx:  # what another server's reaper writes
                tx.execute(update(SessionServer).values(reaped_at=utc_now()))
        finally:
            database.close()
        deadline = time.monotonic() + 30
        with api_client(server) as client:
            while time.monotonic() < deadline:
                status = client.get(f"/api/v1/sessions/{created['id']}").json()["status"]
                if status not in ("starting", "ready", "running", "paused"):
                    break
                time.sleep(0.25)
        assert status == "ended", status
        assert "took this one for dead" in server.log()
