"""A real `tandem serve` in a subprocess on 127.0.0.1, for tests that go through real sockets.

Usable from any test package: ``from tests.server.live_server import LiveServer``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx

REPO_ROOT = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 90.0


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class LiveServer:
    """`python -m server.cli serve` with its own data dir; `env` adds TANDEM_* settings."""

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None) -> None:
        self.data_dir = data_dir
        self.port = free_port()
        self.base_url = f"http://127.0.0.1:{self.port}"
        self.ws_url = f"ws://127.0.0.1:{self.port}"
        self.log_path = data_dir / "server.log"
        self._env = {
            **os.environ,
            "TANDEM_DATA_DIR": str(data_dir),
            "MS_ASSET_DIR": os.environ.get("MS_ASSET_DIR", str(REPO_ROOT / ".tandem/ms_assets")),
            **(env or {}),
        }
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> LiveServer:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        log = open(self.log_path, "ab")  # noqa: SIM115 - the child owns it for its lifetime
        self.process = subprocess.Popen(
            [sys.executable, "-m", "server.cli", "serve", "--port", str(self.port),
             "--log-level", "warning"],
            cwd=REPO_ROOT, env=self._env, stdout=log, stderr=subprocess.STDOUT,
        )
        log.close()
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"tandem serve exited early:\n{self.log()}")
            with contextlib.suppress(httpx.HTTPError):
                if httpx.get(f"{self.base_url}/healthz", timeout=2).status_code == 200:
                    return self
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"tandem serve did not come up:\n{self.log()}")

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGINT)  # uvicorn's graceful shutdown ends the sessions
        try:
            self.process.wait(60)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(10)

    @contextlib.contextmanager
    def running(self) -> Iterator[LiveServer]:
        self.start()
        try:
            yield self
        finally:
            self.stop()


def create_session(server: LiveServer, *, start: bool = True, **body: object) -> dict:
    """POST /api/v1/sessions (default task pick_place), optionally start it; the created body."""
    payload = {"task": "pick_place", **body}
    with httpx.Client(base_url=server.base_url, timeout=180) as client:
        response = client.post("/api/v1/sessions", json=payload)
        response.raise_for_status()
        created = response.json()
        if start:
            client.post(f"/api/v1/sessions/{created['id']}/start").raise_for_status()
    return created


def end_session(server: LiveServer, session_id: str) -> dict:
    with httpx.Client(base_url=server.base_url, timeout=60) as client:
        response = client.post(f"/api/v1/sessions/{session_id}/end")
        return response.json()
