"""`cancel_and_wait`: stop a background task on the way out, whatever it raises.

The operator runs several things at once (the input stream, the pinger, the episode plan, a
hand shaping while the arm moves). When one part ends, on its own result or on an error, the
others are cancelled and awaited so that none outlives its episode or session; what they raise
while being cancelled is not the caller's result, so it is dropped here.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any


async def cancel_and_wait(task: asyncio.Future[Any] | None) -> None:
    """Cancel `task` if it is still running and wait for it to finish, suppressing the
    cancellation and any error it raises on the way out. None and finished tasks are left as
    they are (a finished task's result or error is for whoever reads it)."""
    if task is None or task.done():
        return
    task.cancel()
    with contextlib.suppress(asyncio.CancelledError, Exception):
        await task
