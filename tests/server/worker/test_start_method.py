"""Session workers are forked from the fork server that preloaded the heavy packages."""

from __future__ import annotations

from pathlib import Path

import pytest

from server.worker.handle import PRELOAD, worker_context
from server.worker.memory import process_memory
from tests.server.live_server import LiveServer, api_client, create_session, end_session


def _parent(pid: int) -> int:
    return int(Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[1])


def _cmdline(pid: int) -> str:
    return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()


def test_a_worker_is_forked_from_the_preloaded_fork_server(live_server: LiveServer) -> None:
    created = create_session(live_server, mode="teleop")
    try:
        with api_client(live_server) as client:
            worker = client.get(f"/api/v1/sessions/{created['id']}").json()["worker"]
        pid = worker["pid"]
        parent = _parent(pid)
        assert live_server.process is not None and parent != live_server.process.pid
        assert "forkserver" in _cmdline(parent) and PRELOAD in _cmdline(parent)
        assert _parent(parent) == live_server.process.pid  # the server's own fork server
        memory = process_memory(pid)
        assert memory is not None and 0 < memory.uss_mb < memory.pss_mb < memory.rss_mb
    finally:
        end_session(live_server, created["id"])


def test_an_unknown_start_method_is_refused() -> None:
    with pytest.raises(ValueError, match="forkserver"):
        worker_context("fork")
