"""Shared fixtures for the sim tests: workcells are expensive to build, so tests share them.

Every test that uses a shared workcell starts with its own `reset(seed)`, so sharing cannot
leak state between tests.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest


@pytest.fixture(scope="session")
def workcell() -> Iterator[Callable[..., object]]:
    """`workcell(task, robot)` -> a shared `sim.workcell.Workcell` (no camera)."""
    from sim.workcell import Workcell

    cache: dict[tuple[str, str], Workcell] = {}

    def get(task: str, robot: str = "xarm7_ability") -> Workcell:
        key = (task, robot)
        if key not in cache:
            cache[key] = Workcell(task, robot)
        return cache[key]

    yield get
    for cell in cache.values():
        cell.close()
