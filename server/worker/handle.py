"""The server's side of one session worker: spawn it, talk to it, notice when it dies.

Everything here runs on the server's event loop and never blocks it: pipes are non-blocking
(`server.worker.ipc`), and the process's exit is noticed through its sentinel fd.
"""

from __future__ import annotations

import asyncio
import multiprocessing
import os
import signal
from collections.abc import Callable

from server.worker.ipc import AsyncPipeReader, AsyncPipeWriter, IpcError
from server.worker.messages import ServerMessage, WorkerConfig

# Never plain fork: the server process runs an event loop and threads, and each worker must build
# its own SAPIEN/Vulkan and torch state. ``forkserver`` forks every worker from one clean process
# that has imported the heavy packages once (`server.worker.preload`), so the workers share those
# pages; ``spawn`` starts each worker from nothing (~2 s and ~300 MB more per session).
START_METHODS = ("forkserver", "spawn")
PRELOAD = "server.worker.preload"


def worker_context(start_method: str) -> multiprocessing.context.BaseContext:
    """The multiprocessing context that starts session workers."""
    if start_method not in START_METHODS:
        raise ValueError(f"worker start method must be one of {START_METHODS}, "
                         f"not {start_method!r}")
    context = multiprocessing.get_context(start_method)
    if start_method == "forkserver":
        context.set_forkserver_preload([PRELOAD])
    return context


class WorkerHandle:
    def __init__(
        self,
        config: WorkerConfig,
        on_message: Callable[[object], None],
        on_exit: Callable[[int | None], None],
        start_method: str = "forkserver",
    ) -> None:
        self.config = config
        self._context = worker_context(start_method)
        self._on_message, self._on_exit = on_message, on_exit
        self._process: multiprocessing.process.BaseProcess | None = None
        self._reader: AsyncPipeReader | None = None
        self._writer: AsyncPipeWriter | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._exited = asyncio.Event()
        self.exit_code: int | None = None

    def start(self) -> None:
        from server.worker.main import worker_main  # the child imports it again by name

        loop = asyncio.get_running_loop()
        self._loop = loop
        inbox_read, inbox_write = self._context.Pipe(duplex=False)
        outbox_read, outbox_write = self._context.Pipe(duplex=False)
        process = self._context.Process(  # type: ignore[attr-defined]
            target=worker_main,
            args=(self.config, inbox_read, outbox_write),
            name=f"tandem-session-{self.config.session_id}",
            daemon=True,
        )
        process.start()
        # The child holds its own duplicates now; closing ours lets EOF mean "the peer is gone".
        inbox_read.close()
        outbox_write.close()
        self._process = process
        self._pipes = (inbox_write, outbox_read)  # keep the Connection objects (they own the fds)
        self._writer = AsyncPipeWriter(inbox_write.fileno(), loop)
        self._reader = AsyncPipeReader(outbox_read.fileno(), self._on_message, self._pipe_eof, loop)
        loop.add_reader(process.sentinel, self._sentinel_ready)

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    @property
    def alive(self) -> bool:
        return self._process is not None and not self._exited.is_set()

    @property
    def coalesced_inputs(self) -> int:
        return self._writer.coalesced if self._writer is not None else 0

    def send(self, message: ServerMessage, coalesce: str | None = None) -> bool:
        """Queue `message` for the worker; False if the worker is gone (its exit is reported)."""
        if self._writer is None or not self.alive:
            return False
        try:
            self._writer.send(message, coalesce)
        except (IpcError, OSError):
            return False
        return True

    def _pipe_eof(self) -> None:
        # The worker closed its end: it exited or is about to. The sentinel reports the exit.
        pass

    def _sentinel_ready(self) -> None:
        assert self._process is not None and self._loop is not None
        self._loop.remove_reader(self._process.sentinel)
        self._process.join(0.5)  # reaps the zombie; the sentinel says it has exited
        self.exit_code = self._process.exitcode
        self._close_pipes()
        self._exited.set()
        self._on_exit(self.exit_code)

    def _close_pipes(self) -> None:
        if self._reader is not None:
            # Drain what the worker wrote before dying (its last events) before closing.
            self._reader.drain()
            self._reader.close()
        if self._writer is not None:
            self._writer.close()
        for conn in getattr(self, "_pipes", ()):
            conn.close()

    async def wait_exit(self, timeout: float) -> bool:
        try:
            await asyncio.wait_for(self._exited.wait(), timeout)
        except TimeoutError:
            return False
        return True

    async def stop(self, timeout: float) -> None:
        """Wait for a worker told to end; terminate it, then kill it, if it does not exit."""
        if self._process is None:
            return
        if await self.wait_exit(timeout):
            return
        self.terminate()
        if await self.wait_exit(2.0):
            return
        self.kill()
        await self.wait_exit(2.0)

    def terminate(self) -> None:
        if self._process is not None and self._process.pid and self.alive:
            try:
                os.kill(self._process.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    def kill(self) -> None:
        if self._process is not None and self._process.pid and self.alive:
            try:
                os.kill(self._process.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
