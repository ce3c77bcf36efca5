"""`cancel_and_wait`: background tasks are stopped and awaited; their exit errors are dropped."""

from __future__ import annotations

import asyncio

import pytest

from clients.sim_operator.cancelling import cancel_and_wait


def test_a_running_task_is_cancelled_and_awaited() -> None:
    async def main() -> asyncio.Task:
        task = asyncio.ensure_future(asyncio.sleep(60))
        await asyncio.sleep(0)
        await cancel_and_wait(task)
        return task

    task = asyncio.run(main())
    assert task.cancelled()


def test_an_error_raised_while_being_cancelled_is_dropped() -> None:
    cleaned = []

    async def failing_cleanup() -> None:
        try:
            await asyncio.sleep(60)
        finally:
            cleaned.append(True)
            raise RuntimeError("cleanup failed")

    async def main() -> asyncio.Task:
        task = asyncio.ensure_future(failing_cleanup())
        await asyncio.sleep(0)
        await cancel_and_wait(task)
        return task

    task = asyncio.run(main())
    assert cleaned == [True] and task.done()
    with pytest.raises(RuntimeError, match="cleanup failed"):
        task.result()


def test_finished_tasks_and_none_are_left_as_they_are() -> None:
    async def boom() -> None:
        raise ValueError("its own error")

    async def main() -> asyncio.Task:
        task = asyncio.ensure_future(boom())
        await asyncio.wait({task})
        await cancel_and_wait(task)  # does not raise: the error is for whoever reads it
        await cancel_and_wait(None)
        return task

    task = asyncio.run(main())
    assert not task.cancelled()
    with pytest.raises(ValueError, match="its own error"):
        task.result()
