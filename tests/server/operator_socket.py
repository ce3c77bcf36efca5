"""A raw-`websockets` operator for protocol tests: explicit seq, every frame visible."""

from __future__ import annotations

import asyncio
import contextlib
import time
from typing import Any

import websockets
from websockets.asyncio.client import ClientConnection

from protocol import (
    ControllerInput,
    Hello,
    Intent,
    Ping,
    Pose,
    decode,
    encode,
)


class OperatorSocket:
    def __init__(self, ws: ClientConnection, binary: bool = False) -> None:
        self.ws = ws
        self.binary = binary
        self.seq = 0
        self.welcome: Any = None

    @classmethod
    async def open(cls, ws_url: str, session_id: str, *, headers: dict[str, str] | None = None
                   ) -> OperatorSocket:
        ws = await websockets.connect(f"{ws_url}/api/v1/sessions/{session_id}/operator",
                                      additional_headers=headers, max_size=None,
                                      open_timeout=30)
        return cls(ws)

    @classmethod
    async def join(cls, ws_url: str, session_id: str, token: str | None = None, *,
                   resume_token: str | None = None, binary: bool = False,
                   headers: dict[str, str] | None = None) -> OperatorSocket:
        """Open, send hello, and wait for the welcome (raises if anything else comes)."""
        operator = await cls.open(ws_url, session_id, headers=headers)
        operator.binary = binary
        await operator.send_raw(encode(Hello(v=1, seq=0, t=time.time(), session_id=session_id,
                                             token=token, resume_token=resume_token,
                                             binary=binary)))
        operator.welcome = await operator.next_message(timeout=30)
        if operator.welcome.type != "welcome":
            raise AssertionError(f"expected welcome, got {operator.welcome!r}")
        return operator

    def next_seq(self) -> int:
        self.seq += 1
        return self.seq

    async def send_raw(self, data: str | bytes) -> None:
        """Send a frame; a server that already closed (e.g. a rejected handshake) is fine:
        the close code says why, see `closed`."""
        with contextlib.suppress(websockets.ConnectionClosed):
            await self.ws.send(data)

    async def send(self, message: Any) -> None:
        await self.ws.send(encode(message, binary=self.binary))

    async def controller(self, p: list[float], *, grip: float = 0.0, trigger: float = 0.0) -> int:
        seq = self.next_seq()
        await self.send(ControllerInput(seq=seq, t=time.time(), pose=Pose(p=p), grip=grip,
                                        trigger=trigger))
        return seq

    async def intent(self, kind: str) -> int:
        seq = self.next_seq()
        await self.send(Intent(seq=seq, t=time.time(), intent=kind))
        return seq

    async def ping(self) -> int:
        seq = self.next_seq()
        await self.send(Ping(seq=seq, t=time.time()))
        return seq

    async def next_message(self, timeout: float = 10.0) -> Any:
        return decode(await asyncio.wait_for(self.ws.recv(), timeout), expect="server")

    async def wait_for(self, predicate: Any, timeout: float = 15.0) -> Any:
        """The first message satisfying `predicate` (others are skipped)."""
        deadline = time.monotonic() + timeout
        while True:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise TimeoutError("no matching message")
            message = await self.next_message(remaining)
            if predicate(message):
                return message

    async def state(self, timeout: float = 15.0) -> Any:
        return await self.wait_for(lambda m: m.type == "state", timeout)

    async def closed(self, timeout: float = 15.0) -> tuple[int | None, list[Any]]:
        """Read until the server closes; (close code, messages received before it)."""
        received: list[Any] = []
        deadline = time.monotonic() + timeout
        try:
            while time.monotonic() < deadline:
                data = await asyncio.wait_for(self.ws.recv(), deadline - time.monotonic())
                received.append(decode(data, expect="server"))
        except websockets.ConnectionClosed:
            pass
        return self.ws.close_code, received

    async def close(self) -> None:
        await self.ws.close()
