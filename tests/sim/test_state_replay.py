"""A replay by env states gives every step the verdict the live run gave it.

This is what ManiSkill's ``--use-env-states`` replay does (and what tests/storage/export replays
through the real tool, on episodes recorded through the server): before each step it sets the
recorded state, steps the recorded action and reads ``success`` from that step. Here the live run
is the privileged scripted controller on each task and robot, several seeds each, or the target
dropped into its goal from a few centimetres with a random spin (it bounces, rolls and settles:
where a step from a state differs most from the live step in velocities and contacts, as the env
state holds no PhysX caches). The replay runs in a second workcell, as the tool builds its own
env. The verdicts must agree at every step, the step where success first fires included.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import sapien
import torch

from sim.scripted import ScriptedController
from sim.workcell import Observation, Workcell

pytestmark = pytest.mark.slow

CASES = [("pick_place", "xarm7_ability"), ("stack", "xarm7_ability"),
         ("insertion", "xarm7_ability"), ("pick_place", "panda")]
SEEDS = range(6)
MAX_STEPS = 400


def _copy(state: Any) -> Any:
    if isinstance(state, dict):
        return {k: _copy(v) for k, v in state.items()}
    return state.clone() if isinstance(state, torch.Tensor) else state


Episode = tuple[list[Any], list[np.ndarray], list[bool]]  # states before each step, actions,
# and the success verdict of each step


def _scripted(cell: Workcell, seed: int) -> Episode:
    obs = cell.reset(seed)
    return _run(cell, obs, ScriptedController(cell).act)


def _dropped(cell: Workcell, seed: int) -> Episode:
    rng = np.random.default_rng(seed)
    obs = cell.reset(seed)
    env = cell.env
    goal = env.goal_pose_world()
    offset = [*rng.uniform(-0.01, 0.01, 2), rng.uniform(0.01, 0.06)]
    env.target.set_pose(sapien.Pose(p=list(goal.p + offset), q=list(goal.q)))
    env.target.set_linear_velocity(torch.tensor(rng.uniform(-0.1, 0.1, 3), dtype=torch.float32))
    env.target.set_angular_velocity(torch.tensor(rng.uniform(-2, 2, 3), dtype=torch.float32))
    return _run(cell, obs, lambda _: cell.spec.rest_action)


def _run(cell: Workcell, obs: Observation, act: Callable[[Observation], np.ndarray]) -> Episode:
    states: list[Any] = []
    actions: list[np.ndarray] = []
    verdicts: list[bool] = []
    for _ in range(MAX_STEPS):
        states.append(_copy(cell.env.get_state_dict()))
        actions.append(np.asarray(act(obs)))
        obs = cell.step(actions[-1])
        verdicts.append(obs.success)
        if obs.success or obs.failure is not None:
            break
    return states, actions, verdicts


@pytest.fixture(scope="module")
def replay_cells() -> Any:
    cells: dict[tuple[str, str], Workcell] = {}

    def get(task: str, robot: str) -> Workcell:
        if (task, robot) not in cells:
            cells[(task, robot)] = Workcell(task, robot)
        return cells[(task, robot)]

    yield get
    for cell in cells.values():
        cell.close()


@pytest.mark.parametrize("play", [_scripted, _dropped], ids=["scripted", "dropped"])
@pytest.mark.parametrize(("task", "robot"), CASES)
def test_every_step_replayed_from_its_state_keeps_its_verdict(
        workcell: Any, replay_cells: Any, task: str, robot: str,
        play: Callable[[Workcell, int], Episode]) -> None:
    live, again = workcell(task, robot), replay_cells(task, robot)
    successes, mismatches = 0, []
    for seed in SEEDS:
        states, actions, verdicts = play(live, seed)
        successes += verdicts[-1]
        again.reset(seed)
        for step, (state, action, verdict) in enumerate(zip(states, actions, verdicts,
                                                            strict=True)):
            again.env.set_state_dict(state)
            if again.step(action).success != verdict:
                mismatches.append((seed, step, verdict))
    print(f"\nstate replay {play.__name__[1:]} {task}/{robot}: {len(SEEDS)} episodes, "
          f"{successes} successes, {len(mismatches)} verdicts flipped")
    assert successes >= 2, "too few successes to test the success verdict"
    assert mismatches == [], mismatches
