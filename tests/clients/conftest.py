"""A real `tandem serve` on 127.0.0.1 for the client tests: a subprocess, its own data dir.

The clients take their API key from ``TANDEM_API_KEY`` (`clients.session.credentials`): the
fixture sets it to the admin key the server's first start wrote, for the whole test session, so
the client library, the bridges and the `tandem operator` subprocesses all use it unchanged.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from clients.session.credentials import API_KEY_ENV
from server.auth.startup import admin_key_path

REPO = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 90.0


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture(scope="session")
def tandem_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """Base URL of a running server (shared by every client test; sessions keep them apart)."""
    port = free_port()
    data_dir = tmp_path_factory.mktemp("tandem-data")
    env = {
        **os.environ,
        "TANDEM_DATA_DIR": str(data_dir),
        "MS_ASSET_DIR": os.environ.get("MS_ASSET_DIR", str(REPO / ".tandem" / "ms_assets")),
    }
    log = open(data_dir / "serve.log", "wb")  # noqa: SIM115 (closed below)
    process = subprocess.Popen(
        [sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.1", "--port", str(port),
         "--log-level", "warning"],
        cwd=REPO, env=env, stdout=log, stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + STARTUP_TIMEOUT_S
    try:
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"tandem serve exited with {process.returncode}; see "
                                   f"{data_dir / 'serve.log'}")
            try:
                if httpx.get(f"{url}/healthz", timeout=1.0, trust_env=False).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            if time.monotonic() > deadline:
                raise RuntimeError(f"tandem serve did not come up in {STARTUP_TIMEOUT_S} s")
            time.sleep(0.2)
        key = pytest.MonkeyPatch()
        key.setenv(API_KEY_ENV, admin_key_path(data_dir).read_text().strip())
        try:
            yield url
        finally:
            key.undo()
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        log.close()
