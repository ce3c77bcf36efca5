"""Length-prefixed frames over the OS pipes between the server and its session workers.

Why not `multiprocessing.Connection.send`: it blocks when the pipe is full, and the server's event
loop must never block on a worker (nor a worker's control loop on the server). So each side has a
non-blocking or threaded writer with *latest-wins slots*: a message sent with a ``coalesce`` key
(operator poses, robot state) replaces an older one with the same key that has not been written
yet, so nothing queues up behind a stalled peer, while messages without a key (intents, commands,
events) are never dropped.

Frames are ``u32 little-endian length | pickle``. Pickle is acceptable because both ends are
processes this server spawned from its own code; nothing from the network is unpickled (operator
messages are decoded and validated by `protocol` before they are forwarded).
"""

from __future__ import annotations

import asyncio
import os
import pickle
import struct
import threading
from collections import deque
from collections.abc import Callable

from server.errors import ServerError

_HEADER = struct.Struct("<I")
MAX_FRAME_BYTES = 16 * 1024 * 1024
_READ_CHUNK = 256 * 1024


class IpcError(ServerError):
    """A corrupt frame or a pipe used after it was closed."""


def encode_frame(message: object) -> bytes:
    payload = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    if len(payload) > MAX_FRAME_BYTES:
        raise IpcError(f"IPC message of {len(payload)} bytes exceeds {MAX_FRAME_BYTES}")
    return _HEADER.pack(len(payload)) + payload


class FrameDecoder:
    """Incremental decoder: feed it bytes as they arrive, get whole messages back."""

    def __init__(self) -> None:
        self._buffer = bytearray()

    def feed(self, data: bytes) -> list[object]:
        self._buffer += data
        messages: list[object] = []
        while len(self._buffer) >= _HEADER.size:
            (size,) = _HEADER.unpack_from(self._buffer)
            if size > MAX_FRAME_BYTES:
                raise IpcError(f"corrupt IPC frame: length {size}")
            end = _HEADER.size + size
            if len(self._buffer) < end:
                break
            messages.append(pickle.loads(bytes(self._buffer[_HEADER.size:end])))
            del self._buffer[:end]
        return messages


# --------------------------------------------------------------------------- asyncio side (server)


class AsyncPipeReader:
    """Reads frames from a pipe fd inside the event loop, without ever blocking it."""

    def __init__(
        self,
        fd: int,
        on_message: Callable[[object], None],
        on_eof: Callable[[], None],
        loop: asyncio.AbstractEventLoop,
    ) -> None:
        self._fd, self._on_message, self._on_eof, self._loop = fd, on_message, on_eof, loop
        self._decoder = FrameDecoder()
        self._open = True
        os.set_blocking(fd, False)
        loop.add_reader(fd, self._readable)

    def _readable(self) -> bool:
        """Read one chunk; returns False when nothing more can be read now."""
        if not self._open:
            return False
        try:
            data = os.read(self._fd, _READ_CHUNK)
        except BlockingIOError:
            return False
        except OSError:
            data = b""
        if not data:
            self.close()
            self._on_eof()
            return False
        try:
            messages = self._decoder.feed(data)
        except Exception:  # noqa: BLE001 - a corrupt stream from a dying worker counts as EOF
            self.close()
            self._on_eof()
            return False
        for message in messages:
            self._on_message(message)
        return True

    def drain(self) -> None:
        """Read everything already in the pipe (e.g. a dead worker's last words)."""
        while self._readable():
            pass

    def close(self) -> None:
        if self._open:
            self._open = False
            self._loop.remove_reader(self._fd)


class AsyncPipeWriter:
    """Writes frames to a pipe fd from the event loop; never blocks, coalesces while congested."""

    def __init__(self, fd: int, loop: asyncio.AbstractEventLoop, max_buffer: int = 4 << 20) -> None:
        self._fd, self._loop, self._max_buffer = fd, loop, max_buffer
        self._buffer = bytearray()
        self._slots: dict[str, object] = {}
        self._watching = False
        self._open = True
        self.coalesced = 0
        """Messages replaced by a newer one before they could be written (a congestion measure)."""
        os.set_blocking(fd, False)

    def send(self, message: object, coalesce: str | None = None) -> None:
        if not self._open:
            raise IpcError("pipe to the worker is closed")
        if coalesce is not None and (self._buffer or self._slots):
            if coalesce in self._slots:
                self.coalesced += 1
            self._slots[coalesce] = message
        else:
            frame = encode_frame(message)
            if len(self._buffer) + len(frame) > self._max_buffer:
                raise IpcError("worker is not reading its pipe (write buffer full)")
            self._buffer += frame
        self._flush()

    def _flush(self) -> None:
        while self._open:
            if not self._buffer and self._slots:
                for message in self._slots.values():
                    self._buffer += encode_frame(message)
                self._slots.clear()
            if not self._buffer:
                break
            try:
                written = os.write(self._fd, self._buffer)
            except BlockingIOError:
                break
            except OSError:  # the worker is gone; its exit is reported by the process monitor
                self.close()
                return
            del self._buffer[:written]
        pending = bool(self._buffer or self._slots)
        if pending and not self._watching and self._open:
            self._loop.add_writer(self._fd, self._flush)
            self._watching = True
        elif not pending and self._watching:
            self._loop.remove_writer(self._fd)
            self._watching = False

    def close(self) -> None:
        if self._open:
            self._open = False
            if self._watching:
                self._loop.remove_writer(self._fd)
                self._watching = False


# --------------------------------------------------------------------------- thread side (worker)


class ThreadedPipeWriter:
    """A background thread that writes frames, so the control loop never waits for the server."""

    def __init__(self, fd: int, name: str = "tandem-ipc-writer") -> None:
        self._fd = fd
        self._cond = threading.Condition()
        self._queue: deque[object] = deque()
        self._slots: dict[str, object] = {}
        self._closing = False
        self.coalesced = 0
        self.broken = False
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def send(self, message: object, coalesce: str | None = None) -> None:
        with self._cond:
            if coalesce is None:
                self._queue.append(message)
            else:
                if coalesce in self._slots:
                    self.coalesced += 1
                self._slots[coalesce] = message
            self._cond.notify()

    def _run(self) -> None:
        while True:
            with self._cond:
                while not (self._queue or self._slots or self._closing):
                    self._cond.wait()
                batch = list(self._queue) + list(self._slots.values())
                self._queue.clear()
                self._slots.clear()
                done = self._closing
            try:
                data = b"".join(encode_frame(m) for m in batch)
                view = memoryview(data)
                while view:
                    view = view[os.write(self._fd, view):]
            except OSError:
                self.broken = True  # the server went away; the worker notices via its reader
                return
            if done:
                with self._cond:
                    if not (self._queue or self._slots):
                        return

    def close(self, timeout: float = 2.0) -> None:
        """Flush what is queued (up to `timeout`) and stop the thread."""
        with self._cond:
            self._closing = True
            self._cond.notify()
        self._thread.join(timeout)


def read_frames_forever(fd: int, on_message: Callable[[object], None]) -> None:
    """Blocking read loop for a worker thread; returns at EOF (the server closed the pipe)."""
    decoder = FrameDecoder()
    while True:
        try:
            data = os.read(fd, _READ_CHUNK)
        except OSError:
            return
        if not data:
            return
        for message in decoder.feed(data):
            on_message(message)
