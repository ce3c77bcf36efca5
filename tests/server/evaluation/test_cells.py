from __future__ import annotations

import pytest

from server.evaluation.cells import (
    CELLS,
    TABLE_I_CELLS,
    episode_seeds,
    parse_cells,
    parse_tasks,
    seed_blocks,
)
from server.evaluation.errors import EvaluationError


def test_parse_cells_and_tasks() -> None:
    assert [c.name for c in parse_cells("all")] == list(CELLS)
    assert [c.name for c in parse_cells("table1")] == list(TABLE_I_CELLS)
    assert "teleop-controller" not in TABLE_I_CELLS
    cells = parse_cells("assist-neural-controller, teleop-vr")
    assert [(c.mode, c.device) for c in cells] == [("assist-neural", "controller"),
                                                  ("teleop", "vr")]
    assert parse_tasks("stack,pick_place,stack") == ("stack", "pick_place")
    for bad in ("teleop", "", "teleop-vr,teleop-vr"):
        with pytest.raises(EvaluationError):
            parse_cells(bad)
    with pytest.raises(EvaluationError):
        parse_tasks("juggle")


def test_seed_blocks_are_consecutive_and_bounded() -> None:
    seeds = episode_seeds(3, 7)
    assert seeds == (3, 4, 5, 6, 7, 8, 9)
    assert seed_blocks(seeds, 3) == [(3, 4, 5), (6, 7, 8), (9,)]
    # What a resumed run has left: gaps split blocks (a session plays consecutive seeds).
    assert seed_blocks((0, 1, 4, 5, 6), 5) == [(0, 1), (4, 5, 6)]
    with pytest.raises(EvaluationError):
        seed_blocks(seeds, 0)
    with pytest.raises(EvaluationError):
        episode_seeds(0, 0)
