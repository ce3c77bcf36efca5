"""Every task is solved by the privileged scripted controller: the task is feasible for the
robot and its success signal fires. Seeds are fixed (the simulation is deterministic per seed);
success rates over more seeds are in the sim report, not asserted here."""

from __future__ import annotations

import pytest

from sim.scripted import ScriptedController, run_scripted_episode

CASES = [
    ("pick_place", "xarm7_ability", 1),
    ("stack", "xarm7_ability", 0),
    ("insertion", "xarm7_ability", 0),
    ("pick_place", "panda", 0),
    ("stack", "panda", 0),
    ("insertion", "panda", 0),
]


@pytest.mark.slow
@pytest.mark.parametrize(("task", "robot", "seed"), CASES)
def test_scripted_controller_solves_the_task(workcell, task: str, robot: str, seed: int) -> None:
    cell = workcell(task, robot)
    result = run_scripted_episode(cell, seed, max_steps=400)
    assert result.success, (task, robot, seed, result)
    assert result.failure is None and result.steps < 400


def test_controller_walks_through_its_phases_and_respects_the_action_layout(workcell) -> None:
    cell = workcell("pick_place", "panda")
    obs = cell.reset(0)
    controller = ScriptedController(cell)
    seen = []
    for _ in range(150):
        action = controller.act(obs)
        assert action.shape == (cell.spec.action_dim,)
        obs = cell.step(action)
        if not seen or seen[-1] != controller.phase:
            seen.append(controller.phase)
    assert seen[:5] == ["rise", "above", "descend", "approach", "close"]
