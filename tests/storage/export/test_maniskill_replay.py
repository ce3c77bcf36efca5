"""Episodes recorded through a real server, exported by ``tandem export maniskill``, replayed by
ManiSkill's own replay tool the way its users run it (``python -m sim.replay``, which registers
Tandem's tasks and then runs ``mani_skill.trajectory.replay_trajectory``), by env states and by
actions: each episode's replayed outcome must be its recorded one.

The set: both robots, every mode (teleop; assist-manual and assist-neural, which have a grasp
policy for xarm7_ability only), and one episode the operator gives up on after 2 s (recorded
``failed``), so that a replay that turned every episode into a success, or none, fails.
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np
import pytest

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.episode import EpisodeLimits
from server.cli import main as tandem
from server.launcher import REPO_ROOT, ServerProcess

pytestmark = pytest.mark.slow

# (robot, mode, device, patience_s): seed 5 of pick_place, which the assisted end-to-end tests
# also play. The last operator gives up after 2 s, mid-reach. The others' outcomes vary from run
# to run (operators act in real time), which is fine: what is checked is that each replay
# reaches the outcome its recording holds.
PLAYS = [
    ("xarm7_ability", "teleop", "controller", 90.0),
    ("xarm7_ability", "assist-manual", "vr", 90.0),
    ("xarm7_ability", "assist-neural", "controller", 90.0),
    ("panda", "teleop", "controller", 90.0),
    ("panda", "teleop", "controller", 2.0),
]
SEED = 5


@dataclass(frozen=True)
class Export:
    robot: str
    h5: Path
    episodes: list[dict]  # the export's JSON episodes: recorded outcome in "success"


@pytest.fixture(scope="session")
def exports(tmp_path_factory: pytest.TempPathFactory) -> list[Export]:
    """``PLAYS`` recorded through ``tandem serve``, exported as one ``.h5`` per robot (ManiSkill
    keeps one env per file, and the robot is part of the env)."""
    root = tmp_path_factory.mktemp("maniskill-replay")
    server = ServerProcess(root / "data")
    with server.running():
        for robot, mode, device, patience in PLAYS:
            config = OperatorConfig(server=server.base_url, api_key=server.api_key,
                                    task="pick_place", robot=robot,
                                    mode=mode, device=device, episodes=1, seed=SEED,
                                    binary=True, limits=EpisodeLimits(patience_s=patience))
            summary = asyncio.run(asyncio.wait_for(run_operator(config), timeout=240)).as_dict()
            assert summary["ok"], (robot, mode, summary["run_error"])
    out = []
    for robot in sorted({p[0] for p in PLAYS}):
        h5 = root / "export" / f"{robot}.h5"
        assert tandem(["export", "maniskill", str(h5), "--data-dir", str(server.data_dir),
                       "--robot", robot]) == 0
        out.append(Export(robot, h5, json.loads(h5.with_suffix(".json").read_text())["episodes"]))
    return out


def _replay(export: Export, workdir: Path, *args: str) -> tuple[str, list[dict], Path]:
    """``python -m sim.replay`` on a copy of the export in ``workdir``; its stdout, the replayed
    JSON episodes (in the export's order: every episode is kept with --allow-failure) and the
    replayed ``.h5``."""
    workdir.mkdir(parents=True)
    h5 = workdir / export.h5.name
    shutil.copy(export.h5, h5)
    shutil.copy(export.h5.with_suffix(".json"), h5.with_suffix(".json"))
    env = {**os.environ, "MS_ASSET_DIR": os.environ.get(
        "MS_ASSET_DIR", str(REPO_ROOT / ".tandem" / "ms_assets"))}
    run = subprocess.run(
        [sys.executable, "-m", "sim.replay", "--traj-path", str(h5), "--save-traj",
         "--allow-failure", *args],
        check=False, cwd=REPO_ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-4000:]
    replayed = next(p for p in workdir.glob(f"{h5.stem}.*.h5"))
    episodes = json.loads(replayed.with_suffix(".json").read_text())["episodes"]
    return run.stdout, episodes, replayed


def _outcomes(export: Export, replayed: list[dict]) -> list[tuple[str, bool, bool]]:
    assert len(replayed) == len(export.episodes)
    return [(e["info"]["tandem_episode_id"], e["success"], bool(r.get("success", False)))
            for e, r in zip(export.episodes, replayed, strict=True)]


def test_the_export_holds_every_robot_and_mode_and_both_outcomes(exports: list[Export]) -> None:
    recorded = [(x.robot, e["info"]["outcome"]) for x in exports for e in x.episodes]
    assert sorted(r for r, _ in recorded) == sorted(p[0] for p in PLAYS)
    assert any(outcome == "succeeded" for _, outcome in recorded), recorded
    assert any(outcome != "succeeded" for _, outcome in recorded), recorded
    for export in exports:
        with h5py.File(export.h5) as f:
            for i, episode in enumerate(export.episodes):
                # T + 1 env states, the task's goal counter among them: what state replay sets.
                held = f[f"traj_{i}/env_states/task/goal_held_steps"]
                assert held.shape == (episode["elapsed_steps"] + 1, 1)


def test_replay_by_env_states_replays_every_episode_and_invents_no_success(
        exports: list[Export], tmp_path: Path) -> None:
    for export in exports:
        out, replayed, _ = _replay(export, tmp_path / export.robot, "--use-env-states")
        n = len(export.episodes)
        assert f"Replayed {n} episodes, {n}/{n}" in out  # --allow-failure keeps them all
        outcomes = _outcomes(export, replayed)
        assert all(again is False for _, recorded, again in outcomes if recorded is False), \
            outcomes


# ManiSkill's replay simulates each step from the recorded state, and a step from a state differs
# from the live one in velocities and contacts (PhysX's caches are not in the state), barely in
# pose: so the task judges the last step of the hold on the pose alone (sim/tasks/base.py).
def test_replay_by_env_states_reaches_each_recorded_success(exports: list[Export],
                                                          tmp_path: Path) -> None:
    for export in exports:
        _, replayed, _ = _replay(export, tmp_path / export.robot, "--use-env-states")
        outcomes = _outcomes(export, replayed)
        assert all(recorded == again for _, recorded, again in outcomes), outcomes


def test_replay_by_actions_reaches_each_recorded_outcome_and_state(exports: list[Export],
                                                                  tmp_path: Path) -> None:
    for export in exports:
        # Two worker processes for the xarm file: ManiSkill spawns them, and they must find the
        # tasks registered too.
        workers = ["-n", "2"] if len(export.episodes) > 1 else []
        _, replayed, h5 = _replay(export, tmp_path / export.robot, *workers)
        outcomes = _outcomes(export, replayed)
        assert all(recorded == again for _, recorded, again in outcomes), outcomes
        # CPU PhysX is deterministic: the actions drive the robot and objects to the recorded
        # final state, not merely to the same verdict.
        with h5py.File(export.h5) as recorded, h5py.File(h5) as again:
            for i in range(len(export.episodes)):
                for group in ("actors", "articulations"):
                    want = recorded[f"traj_{i}/env_states/{group}"]
                    got = again[f"traj_{i}/env_states/{group}"]
                    for name in want:
                        np.testing.assert_allclose(got[name][-1], want[name][-1], atol=1e-5,
                                                   err_msg=f"traj_{i} {group}/{name}")


def test_sim_replay_is_maniskills_tool() -> None:
    """``python -m sim.replay --help`` is ManiSkill's replay help: the same tool, not a copy."""
    run = subprocess.run([sys.executable, "-m", "sim.replay", "--help"], check=False,
                         cwd=REPO_ROOT, capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert "--use-env-states" in run.stdout and "--traj-path" in run.stdout
