"""`ServerProcess`: a `tandem serve` in a child process on a free loopback port.

For what must go through real sockets without an already running server: the loop benchmark
and the integration tests. The child is the real server (`python -m server.cli serve`). Its
first start creates the admin key (`server.auth.startup`) in the data directory: `api_key`
reads it, so whoever started the server can call it (the tests' fixture key is this one).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections.abc import Iterator, Sequence
from pathlib import Path

from server.auth.startup import admin_key_path
from server.errors import ServerError

REPO_ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class ServerProcess:
    """`tandem serve` with its own data directory; `env` adds ``TANDEM_*`` settings."""

    def __init__(self, data_dir: Path, env: dict[str, str] | None = None,
                 startup_timeout_s: float = 90.0, log_level: str = "warning",
                 serve_args: Sequence[str] | None = None, port: int | None = None) -> None:
        # Absolute: the server runs in the repository root, and a relative path would put its
        # database and recordings there rather than where the caller meant.
        self.data_dir = Path(data_dir).absolute()
        self.port = free_port() if port is None else port
        self.base_url = f"http://127.0.0.1:{self.port}"
        self.ws_url = f"ws://127.0.0.1:{self.port}"
        self.log_path = self.data_dir / "server.log"
        self.startup_timeout_s = startup_timeout_s
        self.log_level = log_level
        self._env = {
            **os.environ,
            "TANDEM_DATA_DIR": str(self.data_dir),
            "MS_ASSET_DIR": os.environ.get("MS_ASSET_DIR",
                                           str(REPO_ROOT / ".tandem" / "ms_assets")),
            **(env or {}),
        }
        self.serve_args = (["--port", str(self.port), "--log-level", log_level]
                           if serve_args is None else list(serve_args))
        """What follows ``tandem serve`` (they must bind `port` for `start` to find it)."""
        self.process: subprocess.Popen[bytes] | None = None

    def start(self) -> ServerProcess:
        self.data_dir.mkdir(parents=True, exist_ok=True)
        with open(self.log_path, "ab") as log:
            self.process = subprocess.Popen(
                [sys.executable, "-m", "server.cli", "serve", *self.serve_args],
                cwd=REPO_ROOT, env=self._env, stdout=log, stderr=subprocess.STDOUT,
            )
        deadline = time.monotonic() + self.startup_timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise ServerError(f"tandem serve exited early:\n{self.log()}")
            if self._healthy():
                return self
            time.sleep(0.2)
        self.stop()
        raise ServerError(f"tandem serve did not come up in {self.startup_timeout_s:.0f} s:\n"
                          f"{self.log()}")

    def _healthy(self) -> bool:
        try:
            with urllib.request.urlopen(f"{self.base_url}/healthz", timeout=2) as response:
                return bool(response.status == 200)
        except (urllib.error.URLError, OSError):
            return False

    @property
    def api_key(self) -> str | None:
        """The admin key the database's first start wrote here; None when there is none (the
        database had keys before: callers then use ``TANDEM_API_KEY``)."""
        path = admin_key_path(self.data_dir)
        return path.read_text().strip() if path.is_file() else None

    @property
    def auth_headers(self) -> dict[str, str]:
        """``Authorization: Bearer <admin key>`` for REST calls."""
        key = self.api_key
        if key is None:
            raise ServerError(f"no admin key in {self.data_dir}: its database had keys before")
        return {"Authorization": f"Bearer {key}"}

    def log(self) -> str:
        return self.log_path.read_text(errors="replace") if self.log_path.exists() else ""

    def stop(self, timeout_s: float = 60.0) -> None:
        """SIGINT (uvicorn's graceful shutdown ends every session), then SIGKILL if need be."""
        if self.process is None or self.process.poll() is not None:
            return
        self.process.send_signal(signal.SIGINT)
        try:
            self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(10)

    @contextlib.contextmanager
    def running(self) -> Iterator[ServerProcess]:
        self.start()
        try:
            yield self
        finally:
            self.stop()
