"""One real pick_place workcell for the worker's part tests (a workcell takes seconds to build;
each test resets it)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from sim.workcell import Workcell


@pytest.fixture(scope="session")
def pick_place() -> Iterator[Workcell]:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


@pytest.fixture(scope="session")
def task_checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny real pick_place task policy (`tests.server.worker.task_policy`)."""
    from tests.server.worker.task_policy import train_tiny_task_policy

    return train_tiny_task_policy(tmp_path_factory.mktemp("task") / "task_pick_place.pt")
