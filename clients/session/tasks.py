"""`cancel_and_wait`: stop a background task on the way out, whatever it raises.

The session client stops its reader this way when it closes or resumes, and the simulated
operators stop theirs (the input stream, the pinger, the episode plan, a hand shaping while the
arm moves) when one part ends, on its own result or on an error: none may outlive its
connection, episode or session. What a task raises while being cancelled is not the caller's
result, so it is dropped here.
"""

from __future__ import annotations

import asyncio
from typing import Any

RECANCEL_AFTER_S = 0.5
"""How long a cancelled task may take to stop before it is cancelled again."""


async def cancel_and_wait(task: asyncio.Future[Any] | None) -> None:
    """Cancel `task` if it is still running and wait for it to finish, dropping what it raises
    on the way out. None and finished tasks are left as they are (a finished task's result or
    error is for whoever reads it).

    A task can swallow a cancellation: Python 3.11's ``asyncio.wait_for`` returns the inner
    result when it lands in the same loop turn as the cancel, and the task runs on (an
    operator's pinger did, in a ``wait_for`` on a pong, and its session never closed). So the
    task is cancelled again until it stops. If the caller itself is cancelled meanwhile, the
    task is cancelled once more and the caller's cancellation goes on up."""
    if task is None or task.done():
        return
    while not task.done():
        task.cancel()
        try:
            await asyncio.wait({task}, timeout=RECANCEL_AFTER_S)
        except asyncio.CancelledError:
            task.cancel()
            raise
    if not task.cancelled():
        task.exception()  # retrieved here (its exit error is not the caller's result)
