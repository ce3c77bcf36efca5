"""`cancel_and_wait`: background tasks are stopped and awaited; their exit errors are dropped."""

from __future__ import annotations

import asyncio

import pytest

from clients.session.tasks import cancel_and_wait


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


def test_a_task_that_swallows_its_cancellation_is_cancelled_again() -> None:
    # What Python 3.11's wait_for does when its inner result lands with the cancel: the task
    # runs on. Waiting on it once would wait forever (an operator's pinger did, and its
    # session never closed).
    swallowed = []

    async def stubborn() -> None:
        try:
            await asyncio.sleep(60)
        except asyncio.CancelledError:
            swallowed.append(True)
        await asyncio.sleep(60)

    async def main() -> asyncio.Task:
        task = asyncio.ensure_future(stubborn())
        await asyncio.sleep(0)
        await cancel_and_wait(task)
        return task

    task = asyncio.run(asyncio.wait_for(main(), timeout=10))
    assert swallowed == [True] and task.cancelled()


def test_the_callers_own_cancellation_goes_on_up_and_stops_the_task_too() -> None:
    async def slow_to_stop() -> None:
        try:
            await asyncio.sleep(60)
        finally:
            await asyncio.sleep(0.2)  # its cleanup takes a while

    async def main() -> tuple[asyncio.Task, bool]:
        task = asyncio.ensure_future(slow_to_stop())
        await asyncio.sleep(0)
        waiter = asyncio.ensure_future(cancel_and_wait(task))
        await asyncio.sleep(0.05)
        waiter.cancel()
        await asyncio.wait({waiter})
        await asyncio.wait({task}, timeout=5)
        return task, waiter.cancelled()

    task, caller_cancelled = asyncio.run(main())
    assert caller_cancelled and task.cancelled()
