"""Scripted demonstrations in the simulator: what a recording would hold, successes only."""

from __future__ import annotations

import numpy as np
import pytest

from policies.task.sim_demos import RECORDED_POINTS, scripted_demonstration


@pytest.mark.slow
def test_a_successful_scripted_attempt_is_a_demonstration_with_clouds_and_commands(
        workcell) -> None:
    cell = workcell("pick_place")
    demo = scripted_demonstration(cell, 1)  # seed 1: the scripted controller succeeds
    assert demo is not None and demo.source == "scripted" and demo.n_steps > 100
    first, second = demo.frames[0], demo.frames[1]
    assert first.command is None and second.command is not None
    assert np.array_equal(second.command, demo.actions[0])
    assert first.points is not None and first.points.shape == (RECORDED_POINTS, 3)
    assert set(first.objects) == {first.target, "box"}
    assert scripted_demonstration(cell, 1, max_steps=5) is None  # not finished: no example
