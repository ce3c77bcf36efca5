"""The simulated operator's own grasp pose as a hand-trial approach."""

from __future__ import annotations

import json

import numpy as np
import pytest

from clients.sim_operator.grasp import get_strategy
from server.cli import main as tandem
from server.evaluation.operator_grip import operator_grip
from sim.objects.catalog import objects_in_split
from sim.scripted.grasps import ability_cage_preshape
from sim.scripted.motion import make_pose, yaw_rotation


def test_the_source_puts_the_hand_where_the_operator_aims_and_waits_open() -> None:
    spec = objects_in_split("train")[0]
    pose = make_pose(yaw_rotation(0.3), np.array([0.45, 0.1, 0.03]))
    grasp = operator_grip("xarm7_ability")(spec, pose, np.random.default_rng(0))
    strategy = get_strategy("xarm7_ability")
    position, rotation = strategy.grasp_pose(pose[:3, 3], pose[:3, :3])
    np.testing.assert_allclose(grasp.ee_pose[:3, 3], position)
    np.testing.assert_allclose(grasp.ee_pose[:3, :3], rotation)
    np.testing.assert_allclose(grasp.pregrasp[:3, 3], strategy.pregrasp(position, rotation))
    np.testing.assert_array_equal(grasp.preshape, ability_cage_preshape())


@pytest.mark.slow
def test_eval_hand_tactile_runs_from_the_operators_grip_with_the_cage_constants(capsys) -> None:
    code = tandem(["eval", "hand-tactile", "--conditions", "resultant-force", "--trials", "2",
                   "--split", "train", "--seed", "1000", "--approach", "operator", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0 and out["plan"]["approach"] == "operator"
    (row,) = out["rows"]
    assert row["trials"] == 2 and row["policy"] == "force-controller(c=0.1,k=0.05,thumb=1)"
