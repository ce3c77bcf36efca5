"""Each failure detector firing in an autonomy session in-process (the real simulator, a real
task policy): the situation is driven through the env (the object put in the hand and falling,
the arm pushed to a limit or away from its targets) or the policy's own output made invalid;
each hands the robot to the operator with its reason as the trigger."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from policies.task.arm_space import MOTION_DIM
from policies.task.policy import TaskPolicy
from server.worker.autonomy.budget import rollout_uncertainties, threshold_for_budget
from server.worker.autonomy.config import AutonomyConfig
from server.worker.autonomy.detectors import DropDetector
from server.worker.events import RecordingClosed
from sim.workcell import Observation, Workcell
from storage.recording import read_episode
from tests.server.worker.autonomy.session import (
    AutonomySession,
    autonomy_session,
    teleport_target,
)


def _until_handed_over(session: AutonomySession, steps: int) -> str:
    for _ in range(steps):
        session.tick()
        if session.state != "policy:task":
            break
    takeover = [c for c in session.controls() if c[0] == "policy:task"]
    assert takeover, f"no hand-over in {steps} steps: {session.controls()}"
    assert takeover[0][1] == "human:correction"
    return takeover[0][2]


def _set_arm(session: AutonomySession, arm_q: np.ndarray) -> None:
    """Put the arm's joints at `arm_q` (a push from outside; the targets stay)."""
    cell = session.runtime.scene.workcell
    obs = session.runtime.scene.obs
    robot = cell.env.agent.robot  # type: ignore[attr-defined]
    qpos = np.asarray(robot.get_qpos()).reshape(-1).copy()
    names = [j.name for j in robot.get_active_joints()]
    for name, value in zip(cell.spec.arm_joint_names, arm_q, strict=True):
        qpos[names.index(name)] = value
    robot.set_qpos(torch.as_tensor(qpos[None], dtype=torch.float32))
    assert obs is not None
    # The next step decides on what the scene observes now (as after a physics step).
    session.runtime.scene._obs = cell.observe()  # type: ignore[attr-defined]


def test_an_object_that_falls_from_the_hand_is_dropped(pick_place: Workcell,
                                                       task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint)
    session.tick()
    ee = session.runtime.scene.obs.ee_pose[:3]
    teleport_target(session, ee + np.array([0.0, 0.0, -0.02]))  # in the hand, lifted ...
    session.tick()
    session.tick()
    assert session.mode.detectors.drop._held and session.state == "policy:task"
    ee = session.runtime.scene.obs.ee_pose[:3]
    teleport_target(session, ee + np.array([0.0, 0.0, -0.12]))  # ... out of it, and it falls
    assert _until_handed_over(session, 30) == "failure:object_dropped"
    obs = session.runtime.scene.obs  # out of the hand when the detector fired
    assert np.linalg.norm(obs.objects[obs.target_object][:3] - obs.ee_pose[:3]) > 0.12


def test_no_progress_towards_the_goal_hands_over(pick_place: Workcell,
                                                 task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, no_progress_s=1.0)
    assert _until_handed_over(session, 60) == "failure:no_progress"
    at = session.last_control().sim_time
    assert 1.0 <= at <= 1.5


def _push_arm(session: AutonomySession, arm: np.ndarray, steps: int) -> str | None:
    """Hold the arm at `arm` from outside for up to `steps` steps; the hand-over's trigger."""
    for _ in range(steps):
        _set_arm(session, arm)
        session.tick()
        if session.state != "policy:task":
            return session.controls()[1][2]
    return None


def test_an_arm_joint_at_its_limit_hands_over(pick_place: Workcell,
                                              task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, joint_limit_margin=0.05)
    session.tick()
    arm = session.runtime.scene.obs.arm_q.copy()
    arm[0] = pick_place.spec.action_upper[0]
    assert _push_arm(session, arm, 3) == "failure:joint_limit"


def test_an_arm_held_away_from_its_targets_is_a_collision(pick_place: Workcell,
                                                          task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, blocked_s=0.1,
                               blocked_error_rad=0.15)
    session.tick()
    arm = session.runtime.scene.obs.arm_q.copy()
    arm[1] += 0.3  # something holds the arm off its targets, step after step
    assert _push_arm(session, arm, 5) == "failure:collision"


def test_uncertainty_above_the_budget_threshold_hands_over(pick_place: Workcell,
                                                           task_checkpoint: Path) -> None:
    # Held out: the policy was trained on seeds from 30000 (`SIM_FIRST_SEED`); the session's
    # seed 3 is one of the rollouts, so a 20 % budget there must ask for help in it.
    policy = TaskPolicy.load(task_checkpoint)
    held_out = rollout_uncertainties(pick_place, policy, seeds=[3], max_steps=80)
    threshold = threshold_for_budget(held_out, budget=0.2)
    assert np.mean(np.asarray(held_out) > threshold) == pytest.approx(0.2, abs=0.02)
    session = autonomy_session(pick_place, task_checkpoint, uncertainty_threshold=threshold,
                               uncertain_steps=1)
    assert _until_handed_over(session, 200) == "failure:uncertain"


def test_a_budget_is_a_fraction_of_steps() -> None:
    assert threshold_for_budget([0.0, 1.0, 2.0, 3.0, 4.0], 0.25) == pytest.approx(3.0)
    with pytest.raises(ValueError, match="budget"):
        threshold_for_budget([1.0], 1.5)
    with pytest.raises(ValueError, match="finite"):
        threshold_for_budget([float("nan")], 0.1)


def test_a_non_finite_proposal_holds_the_step_and_hands_over(pick_place: Workcell,
                                                             task_checkpoint: Path,
                                                             tmp_path: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, tmp_path)
    for _ in range(3):
        session.tick()
    in_force = session.actions[-1]
    ensemble = session.mode.policy.ensemble
    with torch.no_grad():  # the network's hand output becomes NaN: validate refuses it
        ensemble.output_mean[MOTION_DIM] = float("nan")
    session.tick()
    assert session.controls()[1][2] == "failure:policy_invalid"
    assert session.state == "hold:correction"  # nobody drives yet: the robot holds
    n_arm = len(pick_place.spec.arm_joint_names)
    np.testing.assert_allclose(session.actions[-1][n_arm:], in_force[n_arm:])
    assert np.all(np.isfinite(session.actions[-1]))
    session.end()
    closed = session.outlet.events(RecordingClosed)
    assert closed and closed[0].totals is not None
    steps = list(read_episode(closed[0].totals.path)[1])
    assert len(steps) == 5 and steps[4].control_source == "hold"
    assert steps[4].trigger == "failure:no_input"
    assert steps[4].policy_proposal is None  # no label from a non-finite proposal


def test_a_policy_that_cannot_produce_an_action_hands_over_without_a_crash(
        pick_place: Workcell, task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint)
    session.tick()
    with torch.no_grad():  # every weight NaN: the pose averaging itself fails
        for parameter in session.mode.policy.ensemble.parameters():
            parameter.fill_(float("nan"))
    session.tick()
    assert session.controls()[1][2] == "failure:policy_invalid"
    for _ in range(3):
        session.tick()
    assert np.all(np.isfinite(session.actions[-1]))


def _seen(ee: tuple[float, float, float], target: tuple[float, float, float],
          goal: tuple[float, float, float]) -> Observation:
    pose = [1.0, 0.0, 0.0, 0.0]
    return Observation(step=0, sim_time=0.0, joint_names=[], qpos=np.zeros(0),
                       qvel=np.zeros(0), arm_q=np.zeros(7), hand_q=np.zeros(6),
                       ee_pose=np.array([*ee, *pose]), objects={"cube": np.array([*target, *pose])},
                       target_object="cube", goal_pose=np.array([*goal, *pose]),
                       success=False, failure=None)


@pytest.mark.parametrize(("released_at", "dropped"), [
    ((0.56, 0.21, 0.10), False),  # over the box, 6 cm off its centre: a placement
    ((0.50, 0.20, 0.02), False),  # landed at the centre
    ((0.66, 0.20, 0.02), True),  # beside the box
    ((0.40, 0.05, 0.02), True),  # back on the table, far from it
])
def test_an_object_let_go_over_its_goal_is_placed_not_dropped(
        released_at: tuple[float, float, float], dropped: bool) -> None:
    detector = DropDetector(AutonomyConfig())
    goal = (0.50, 0.20, 0.01)  # the box's floor, centre
    detector.reset(_seen((0.40, 0.0, 0.30), (0.40, 0.0, 0.02), goal))
    assert detector.update(_seen((0.50, 0.20, 0.25), (0.50, 0.20, 0.14), goal)) is None  # held
    # The hand opens and stays up: the object is 0.2 m+ below it, where the policy let it go.
    verdict = detector.update(_seen((released_at[0], released_at[1], 0.45), released_at, goal))
    assert verdict == ("object_dropped" if dropped else None)
