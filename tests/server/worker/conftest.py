"""One real pick_place workcell for the worker's part tests (a workcell takes seconds to build;
each test resets it)."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from sim.workcell import Workcell


@pytest.fixture(scope="session")
def pick_place() -> Iterator[Workcell]:
    cell = Workcell("pick_place")
    yield cell
    cell.close()

