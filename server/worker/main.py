"""A session worker process: build the workcell and teleop, report ready, run the loop.

Started by `WorkerHandle` with the spawn method. The reader thread starts before the heavy
imports, so operator input that arrives while ManiSkill loads is conflated in the mailbox instead
of filling the pipe. Whatever goes wrong is reported as `WorkerFatal` before the process exits
non-zero; the server then marks the session failed.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
import traceback
from multiprocessing.connection import Connection

from server.worker.ipc import ThreadedPipeWriter, read_frames_forever
from server.worker.mailbox import InputMailbox
from server.worker.messages import WorkerConfig, WorkerFatal, WorkerReady

log = logging.getLogger("tandem.worker")


def _start_reader(inbox_fd: int, mailbox: InputMailbox) -> None:
    def read() -> None:
        try:
            read_frames_forever(inbox_fd, mailbox.deliver)
        finally:
            mailbox.mark_server_gone()

    threading.Thread(target=read, name="tandem-ipc-reader", daemon=True).start()


def _one_thread_per_worker() -> None:
    """A worker is one session on one core: intra-op thread pools (OpenMP/MKL/torch) only add
    contention when several workers share a small machine, and the tensors here are tiny."""
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(name, "1")


def worker_main(config: WorkerConfig, inbox: Connection, outbox: Connection) -> None:
    started = time.monotonic()
    _one_thread_per_worker()
    logging.basicConfig(level=logging.INFO,
                        format=f"%(asctime)s worker[{config.session_id}] %(levelname)s %(message)s")
    # SIGTERM (the server stopping us) ends the session cleanly through the normal path.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    mailbox = InputMailbox()
    _start_reader(inbox.fileno(), mailbox)
    writer = ThreadedPipeWriter(outbox.fileno())
    runtime = None
    try:
        import torch

        from server.worker.build import build_runtime
        from server.worker.teleop import TeleopMapper
        from sim.workcell import Workcell

        torch.set_num_threads(1)
        workcell = Workcell(config.task, config.robot)
        mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
        mapper.warm_up()
        runtime = build_runtime(config, workcell, mapper, writer)  # policies, first scene
        writer.send(WorkerReady(
            pid=os.getpid(), joint_names=list(workcell.spec.action_joint_names),
            control_hz=workcell.control_hz, alignments=mapper.alignments(),
            startup_s=time.monotonic() - started,
        ))
        runtime.run(mailbox)
        writer.send(runtime.report())
    except BaseException as exc:  # noqa: BLE001 - report anything, then exit non-zero
        if runtime is not None and not isinstance(exc, Exception):
            runtime.end_session("worker_stopped")  # SIGTERM: still close the recordings
            runtime.join_recordings()
        writer.send(WorkerFatal(f"{type(exc).__name__}: {exc}", traceback.format_exc()))
        writer.close()
        os._exit(1)
    writer.close()
    os._exit(0)  # skip interpreter teardown (SAPIEN/Vulkan atexit work): everything is flushed
