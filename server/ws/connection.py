"""One operator WebSocket's outgoing side: a sender task, per-connection seq, latest-wins state.

Messages are stamped with this connection's ``seq`` and the server clock as they are written, so
``seq`` counts exactly what this client received. State goes through a one-message slot (a slow
client gets the newest state, never a backlog); everything else queues in order, bounded.

Every close goes through `OperatorConnection.close`, which fits the reason to the WebSocket
limit (`protocol.limits.close_reason`: 123 bytes of UTF-8, cut on a character boundary), so a
reason quoting what a client sent can never make the close frame itself fail.
"""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import logging
import time
from collections import deque
from dataclasses import dataclass

from pydantic import BaseModel
from starlette.websockets import WebSocket, WebSocketDisconnect

from protocol import CloseCode, ErrorMessage, Event, ProtocolError, State, encode
from protocol.limits import close_reason

log = logging.getLogger(__name__)

MAX_QUEUED_MESSAGES = 512
# What sending on a socket the client has left raises (Starlette, uvicorn's transports).
_GONE = (WebSocketDisconnect, RuntimeError, OSError)
_connection_ids = itertools.count(1)


@dataclass(frozen=True)
class _Close:
    code: int
    reason: str


class OperatorConnection:
    def __init__(self, websocket: WebSocket) -> None:
        self.websocket = websocket
        self.id = next(_connection_ids)
        self.binary = False
        self._seq = 0  # of the next message written
        self._state: State | None = None
        self._queue: deque[BaseModel | _Close] = deque()
        self._wake = asyncio.Event()
        self._closing: _Close | None = None
        self.closed = asyncio.Event()
        self.dropped_messages = 0
        self.sent_states = 0
        self._task: asyncio.Task[None] | None = None

    def start(self) -> None:
        self._task = asyncio.get_running_loop().create_task(self._run(), name=f"ws-send-{self.id}")

    @property
    def is_closing(self) -> bool:
        return self._closing is not None

    # ------------------------------------------------------------------ queueing (never blocks)

    def send_state(self, state: State) -> None:
        if self._closing is None:
            self._state = state
            self._wake.set()

    def send(self, message: BaseModel) -> None:
        if self._closing is not None:
            return
        if len(self._queue) >= MAX_QUEUED_MESSAGES:
            self._queue.popleft()  # a client that stops reading loses its oldest messages
            self.dropped_messages += 1
        self._queue.append(message)
        self._wake.set()

    def error(self, code: str, message: str, *, ref_seq: int | None = None, fatal: bool = False
              ) -> None:
        self.send(ErrorMessage(seq=0, t=0.0, code=code, message=message, ref_seq=ref_seq,
                               fatal=fatal))

    def event(self, kind: str, *, step: int | None = None, episode: int | None = None,
              data: dict | None = None) -> None:
        self.send(Event(seq=0, t=0.0, kind=kind, step=step, episode=episode, data=data or {}))

    def close(self, code: int, reason: str = "") -> None:
        """Send what is queued, then close with `code`. Idempotent; the first code wins. `reason`
        may be anything (a client's text included): it is cut to fit the close frame."""
        if self._closing is None:
            self._closing = _Close(code, close_reason(reason))
            self._queue.append(self._closing)
            self._wake.set()

    async def wait_closed(self, timeout: float) -> None:
        try:
            await asyncio.wait_for(self.closed.wait(), timeout)
        except TimeoutError:
            if self._task is not None:
                self._task.cancel()

    # ------------------------------------------------------------------ the sender task

    async def _run(self) -> None:
        try:
            while True:
                await self._wake.wait()
                self._wake.clear()
                while self._queue:
                    item = self._queue.popleft()
                    if isinstance(item, _Close):
                        await self._close_socket(item)
                        return
                    await self._write(item)
                state, self._state = self._state, None
                if state is not None:
                    await self._write(state)
                    self.sent_states += 1
        except _GONE:
            pass  # the client went away; the receive side sees the disconnect
        except Exception:  # a server bug: say so now, not as "Task exception was never retrieved"
            log.exception("operator connection %d: the sender failed", self.id)
            with contextlib.suppress(Exception):
                await self.websocket.close(code=CloseCode.INTERNAL_ERROR,
                                           reason=close_reason("server error"))
        finally:
            self.closed.set()

    async def _write(self, message: BaseModel) -> None:
        stamped = message.model_copy(update={"seq": self._seq, "t": time.time()})
        try:
            data = encode(stamped, binary=self.binary)
        except ProtocolError as exc:  # e.g. a state value beyond float32 in binary: skip it
            log.warning("operator connection %d: %s not sent: %s", self.id,
                        type(message).__name__, exc)
            return
        self._seq += 1  # seq counts what this client received
        if isinstance(data, bytes):
            await self.websocket.send_bytes(data)
        else:
            await self.websocket.send_text(data)

    async def _close_socket(self, close: _Close) -> None:
        try:
            await self.websocket.close(code=close.code, reason=close.reason)
        except _GONE:
            pass  # already closed by the client
