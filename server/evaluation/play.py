"""Playing blocks of seeds through a real server, one simulated operator per block, several
blocks at once: what `tandem eval modes` (`server.evaluation.harness`) and `tandem eval
autonomy` (`server.evaluation.autonomy`) share.

Each finished episode becomes an `EpisodeRecord`, appended to the results file at once (an
interrupted run keeps it) and to the run's list. A block whose operator stops (a run error, or
no progress within its timeout: seen once, a session that stayed connected after its last
episode) records its unplayed seeds as a run error rather than stall the evaluation.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Iterator, Sequence
from typing import Any, TypeVar

from clients.sim_operator import OperatorConfig, RunSummary, run_operator
from clients.sim_operator.episode import EpisodeResult
from server.evaluation.cells import Cell
from server.evaluation.records import EpisodeRecord, RecordFile

Progress = Callable[[str], None]
Job = TypeVar("Job")


async def play_block(operator: OperatorConfig, *, task: str, cell: Cell, seeds: Sequence[int],
                     robot: str | None, timeout_s: float, label: str, results: RecordFile,
                     collected: list[EpisodeRecord], errors: list[dict[str, Any]],
                     progress: Progress, counter: Iterator[int], total: int,
                     describe: Callable[[EpisodeRecord], str]) -> None:
    """One operator plays `seeds` (its config's ``episodes`` and ``seed``); each episode is
    reported as ``[n/total] <label> seed <s><describe(record)>``."""
    identity: dict[str, str | None] = {"session_id": None, "robot": robot}
    finished: list[EpisodeRecord] = []  # this block's episodes (lanes share `collected`)

    def on_connected(summary: RunSummary) -> None:
        identity.update(session_id=summary.session_id, robot=summary.robot)

    def on_episode(index: int, result: EpisodeResult) -> None:
        record = EpisodeRecord.from_result(task, cell, identity["robot"],
                                           identity["session_id"], result, seeds[index])
        results.append(record)
        collected.append(record)
        finished.append(record)
        progress(f"[{next(counter)}/{total}] {label} seed {record.seed}{describe(record)}")

    try:
        summary = await asyncio.wait_for(
            run_operator(operator, on_episode, connected=on_connected), timeout=timeout_s)
        run_error, played = summary.run_error, len(summary.episodes)
    except TimeoutError:
        run_error, played = "the operator stopped making progress (job timeout)", len(finished)
    if run_error is not None:
        missing = tuple(seeds[played:])
        errors.append({"task": task, "cell": cell.name, "seeds": list(missing),
                       "error": run_error})
        results.append_run_error(task, cell.name, missing, run_error)
        progress(f"run error in {label} seeds {list(missing)}: {run_error}")


async def in_lanes(jobs: Sequence[Job], concurrency: int,
                   play: Callable[[Job], Awaitable[None]]) -> None:
    """Play `jobs` in order, `concurrency` at once (each lane takes the next when it is free)."""
    queue: asyncio.Queue[Job] = asyncio.Queue()
    for job in jobs:
        queue.put_nowait(job)

    async def lane() -> None:
        while not queue.empty():
            await play(queue.get_nowait())

    await asyncio.gather(*(lane() for _ in range(min(concurrency, len(jobs)))))


def episode_counter(total: int) -> Iterator[int]:
    """1, 2, ... for the progress lines (never exhausted: a lane may report beyond `total`)."""
    return iter(range(1, total + 1_000_000))
