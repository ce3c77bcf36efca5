"""One real `tandem serve` for the socket tests of `tests/server` (started on first use)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.server.live_server import LiveServer

# Short limits so the liveness paths run in test time; documented defaults are tested in
# test_settings.py.
TEST_SERVER_ENV = {
    "TANDEM_LIMITS__HELLO_TIMEOUT_S": "1",
    "TANDEM_LIMITS__RESUME_GRACE_S": "3",
    "TANDEM_LIMITS__RATE_VIOLATIONS_BEFORE_CLOSE": "2",
    "TANDEM_LIMITS__MALFORMED_BEFORE_CLOSE": "5",
    "TANDEM_RECORD_POINTS": "64",
    "TANDEM_WORKER_STALL_TIMEOUT_S": "5",
    # The authorization matrix and schemathesis send hundreds of bad keys from 127.0.0.1 on
    # purpose; the limit itself is tested on a server of its own (tests/server/auth).
    "TANDEM_AUTH_FAILURES_PER_MINUTE": "1000000",
    # No retraining jobs run on the shared server (the matrix queues some): tests/server/
    # retraining starts servers of its own for that.
    "TANDEM_RETRAIN__SCHEDULER": "false",
}


@pytest.fixture(scope="session")
def live_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    server = LiveServer(tmp_path_factory.mktemp("tandem-server"), TEST_SERVER_ENV)
    with server.running():
        yield server


@pytest.fixture(scope="session")
def task_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny real pick_place task policy (`tests.server.worker.task_policy`), trained once."""
    from tests.server.worker.task_policy import train_tiny_task_policy

    return train_tiny_task_policy(tmp_path_factory.mktemp("task") / "task_pick_place.pt")
