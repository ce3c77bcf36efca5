"""The simulated corrector in autonomy sessions through a real `tandem serve`: each failure
detector hands the robot over in a real session (the shipped pick_place task policy driving),
and the corrector takes over, corrects by teleoperation and hands back; on its own judgement it
presses "take over" itself. A correction hands its grasp to the grasp policy (the corrector's
default) or teleoperates it.

The detectors are made to fire by the session's ``autonomy`` settings at creation (a threshold
the ordinary run crosses at once: the arm lags its targets by more than 0.1 mrad, the
uncertainty is above 1e-6, ...), or by a registered checkpoint whose output is NaN
(``policy_invalid``); the object dropped is the shipped policy's own release beside the box
on seed 21000 (the cloud is seeded by the episode, so the run repeats)."""

from __future__ import annotations

import asyncio
from collections.abc import Iterator
from dataclasses import replace

import pytest
import torch

from clients.sim_operator import OperatorConfig, run_operator
from clients.sim_operator.corrector import EXPERT, CorrectorHabits
from clients.sim_operator.episode import EpisodeLimits, EpisodeResult
from policies.checkpoints import load_checkpoint, save_checkpoint
from policies.task.arm_space import MOTION_DIM
from policies.task.checkpoint import default_task_path
from server.policies.storage_access import open_server_storage
from server.policies.versions import register_checkpoint
from tests.server.live_server import LiveServer

pytestmark = pytest.mark.slow

SERVER_ENV = {"TANDEM_RECORD_POINTS": "0", "TANDEM_EPISODE_TIME_LIMIT_S": "20"}
QUIET = {"uncertainty_threshold": 1e9}
"""The uncertainty detector out of the way of the one a test is about."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    live = LiveServer(tmp_path_factory.mktemp("tandem-corrector"), SERVER_ENV)
    with live.running():
        yield live


def corrected_episode(server: LiveServer, seed: int, autonomy: dict[str, bool | int | float],
                      corrector: CorrectorHabits = EXPERT) -> EpisodeResult:
    config = OperatorConfig(server=server.base_url, api_key=server.api_key, mode="autonomy",
                            seed=seed, autonomy=autonomy, corrector=corrector,
                            binary=True, limits=EpisodeLimits(patience_s=120.0),
                            rest_timeout_s=180.0)  # a loaded machine starts workers slowly
    summary = asyncio.run(run_operator(config))
    assert summary.run_error is None, summary.run_error
    (result,) = summary.episodes
    return result


def takeovers(result: EpisodeResult) -> list[str]:
    return [c["trigger"] for c in result.controls
            if c["previous_state"] == "policy:task"
            and c["state"] in ("human:correction", "hold:correction")]


def assert_corrected_and_handed_back(result: EpisodeResult, trigger: str) -> None:
    assert takeovers(result)[0] == trigger, result.controls
    states = [c["state"] for c in result.controls]
    first = states.index("human:correction")
    # The corrector drove (its grasp came up), then gave the robot back to the policy.
    assert result.plan.corrections >= 1 and result.plan.grasped
    assert result.plan.corrector_hand_backs >= 1
    assert "policy:task" in states[first:], result.controls
    back = states.index("policy:task", first)
    assert result.controls[back]["trigger"] == "manual"


@pytest.mark.parametrize(("trigger", "settings"), [
    ("failure:no_progress", {"no_progress_s": 0.5}),
    ("failure:joint_limit", {"joint_limit_margin": 1.0}),
    ("failure:collision", {"blocked_error_rad": 1e-4, "blocked_s": 0.05}),
    ("failure:uncertain", {"uncertainty_threshold": 1e-6, "uncertain_steps": 1}),
])
def test_a_detector_hands_over_and_the_corrector_corrects_and_hands_back(
        server: LiveServer, trigger: str, settings: dict[str, float]) -> None:
    result = corrected_episode(server, 3, {**QUIET, **settings})
    assert_corrected_and_handed_back(result, trigger)


def test_a_drop_hands_over_to_the_corrector(server: LiveServer) -> None:
    # Seed 21000: the shipped policy grasping by itself lets the object go beside the box, more
    # than 5 cm from its goal: a drop by the detector's rule. The corrector takes the robot (the
    # object may land in the box meanwhile: then the episode succeeds before there is anything
    # to hand back).
    result = corrected_episode(server, 21000, {**QUIET, "grasp_handoff": False})
    assert takeovers(result)[0] == "failure:object_dropped"
    assert result.plan.corrections >= 1


def test_the_corrector_lets_the_task_policy_hand_its_grasp_over_and_carry(
        server: LiveServer) -> None:
    # Tuning seed 21013 (`cylinder_00`, which the task policy alone fails to grasp), the grasp
    # handed to the grasp policy (sessions' default): the grasp policy backs off to approach,
    # grasps and lifts, the task policy carries and places it. A person watching sees a grasp
    # happen: neither the grasp's approach nor the carry is "heading away", and the patience
    # for a grasp is spent on none of it.
    result = corrected_episode(server, 21013, QUIET)
    states = [c["state"] for c in result.controls]
    timeline = [(c["state"], c["trigger"], c.get("step")) for c in result.controls]
    assert "policy:task>policy:grasp" in states and "policy:task+grasp_held" in states, (
        timeline, result.plan.own_takeovers)
    # Nor is the hand rising from the object it let go of in the box (once seen as "away").
    assert result.plan.own_takeovers == [] and result.plan.corrections == 0, timeline
    assert result.success, timeline


def test_the_corrector_takes_over_on_its_own_judgement(server: LiveServer) -> None:
    # No detector: the corrector presses take over when the policy's grasp is not happening.
    # Its correction is teleoperated here (no grasp policy asked for).
    impatient = replace(EXPERT, grasp_patience_s=1.0, away_m=1.0, grasp_assist=False)
    result = corrected_episode(server, 3, {"detectors": False}, impatient)
    assert takeovers(result)[0] == "takeover:button"
    assert result.plan.own_takeovers[0] == "no_grasp"
    assert_corrected_and_handed_back(result, "takeover:button")
    assert result.plan.grasp_requests == 0
    assert not any(c["source"] == "policy:grasp" for c in result.controls)


def test_a_correction_hands_its_grasp_to_the_grasp_policy_and_back_to_the_task_policy(
        server: LiveServer) -> None:
    result = corrected_episode(server, 3, {**QUIET, "no_progress_s": 0.5})
    assert_corrected_and_handed_back(result, "failure:no_progress")
    states = [c["state"] for c in result.controls]
    assert "correction+policy:grasp" in states, result.controls
    assert result.plan.grasp_requests >= 1
    # The grasp policy lifted it (within the corrector's two tries), the hand held it, and
    # the corrector handed back to the task policy from there.
    held = states.index("human:correction+grasp_held")
    assert result.plan.policy_lifts >= 1
    assert states[held + 1] == "policy:task", result.controls


@pytest.fixture(scope="module")
def nan_server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LiveServer]:
    """A server whose registered task policy outputs NaN for the hand (validate refuses it)."""
    root = tmp_path_factory.mktemp("tandem-corrector-nan")
    live = LiveServer(root / "data", SERVER_ENV)
    with live.running():
        checkpoint = load_checkpoint(default_task_path("pick_place"), "task")
        state = {k: v.clone() for k, v in checkpoint.state_dict.items()}
        state["output_mean"][MOTION_DIM] = float("nan")
        path = root / "task_pick_place_nan.pt"
        save_checkpoint(path, replace(checkpoint, state_dict=state, metadata={
            **checkpoint.metadata, "note": "test: NaN hand output"}))
        assert torch.isnan(load_checkpoint(path, "task").state_dict["output_mean"]).any()
        database, store = open_server_storage(f"sqlite:///{live.data_dir / 'tandem.db'}",
                                              str(live.data_dir))
        try:
            register_checkpoint(database, store, "task_pick_place", path, promote=True)
        finally:
            database.close()
        yield live


def test_an_invalid_proposal_hands_over_and_the_corrector_corrects(
        nan_server: LiveServer) -> None:
    result = corrected_episode(nan_server, 3, QUIET)
    assert_corrected_and_handed_back(result, "failure:policy_invalid")
    # Every hand-back meets the same NaN: handed over again at once, and the corrector, out of
    # hand-backs, finishes the task itself.
    assert takeovers(result)[1:2] == ["failure:policy_invalid"]
