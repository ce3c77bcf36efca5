"""The CLI in a real pseudo-terminal: cbreak key reading, session creation, status line, quit."""

from __future__ import annotations

import os
import pty
import select
import subprocess
import sys
import time

import pytest

from tests.clients.conftest import REPO


def _read_until(fd: int, needle: bytes, deadline: float, seen: bytearray) -> bool:
    while time.monotonic() < deadline:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                seen.extend(os.read(fd, 4096))
            except OSError:
                return needle in seen
        if needle in seen:
            return True
    return False


@pytest.mark.slow
def test_keyboard_cli_creates_a_session_streams_keys_and_quits(tandem_server: str) -> None:
    primary, secondary = pty.openpty()
    process = subprocess.Popen(
        [sys.executable, "-m", "clients.controller_bridge", "--device", "keyboard",
         "--server", tandem_server, "--task", "pick_place", "--robot", "panda",
         "--duration", "60"],
        cwd=REPO, stdin=secondary, stdout=secondary, stderr=secondary, close_fds=True)
    os.close(secondary)
    seen = bytearray()
    try:
        assert _read_until(primary, b"session ", time.monotonic() + 120, seen), seen.decode()
        for _ in range(20):  # "w" presses, as a held key's auto-repeat would send them
            os.write(primary, b"w")
            time.sleep(0.05)
        assert _read_until(primary, b"control human", time.monotonic() + 20, seen), seen.decode()
        os.write(primary, b"q")
        assert process.wait(timeout=60) == 0, seen.decode()
        _read_until(primary, b"intents in", time.monotonic() + 5, seen)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        os.close(primary)
    text = seen.decode(errors="replace")
    assert "streaming keyboard 'terminal'" in text and "sent " in text
