"""AutonomyMode in-process with the real simulator and a real (tiny) task policy: the policy
drives both parts, the operator takes over by button or by motion and hands back, the policy
continues from what they left, nothing jumps at either hand-over, and the recording holds the
policy's proposal on every step (the DAgger label) and each take-over's pre-intervention
window."""

from __future__ import annotations

import re
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pyarrow.parquet as pq
import pytest

from protocol import IntentKind
from protocol.vocabulary import EventKind
from server.arbiter import Signal
from server.worker.events import EpisodeEnded, RecordingClosed
from sim.workcell import Workcell
from storage.export.lerobot import export_lerobot
from storage.export.maniskill import export_maniskill
from storage.export.rerun_export import export_rerun
from storage.recording import read_episode
from tests.server.worker.autonomy.session import (
    STILL,
    AutonomySession,
    autonomy_session,
    correct_once,
    max_change,
)

N_ARM = 7


def _run_policy(session: AutonomySession, steps: int) -> None:
    for _ in range(steps):
        session.tick()
    assert session.state == "policy:task", session.controls()


def test_the_policy_drives_arm_and_hand_and_the_intents_mean_take_over_and_hand_back(
        pick_place: Workcell, task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint)
    _run_policy(session, 5)
    parts = session.runtime.control.parts
    assert (parts.arm.value, parts.hand.value) == ("policy:task", "policy:task")
    assert session.controls() == [("hold", "policy:task", "manual")]
    mode = session.mode
    assert [mode.intent_signal(i) for i in (IntentKind.TAKE_OVER, IntentKind.HAND_BACK,
                                            IntentKind.REQUEST_GRASP)] == [
        Signal.TAKE_OVER_BUTTON, Signal.HAND_BACK, Signal.GRASP_REQUESTED]
    # What ran is what the policy proposed, step after step.
    annotation = mode.annotate(session.runtime.control)
    assert annotation.policy_proposal is not None
    np.testing.assert_allclose(session.actions[-1], annotation.policy_proposal)


def test_take_over_by_button_then_hand_back_without_a_jump(pick_place: Workcell) -> None:
    from policies.task.checkpoint import default_task_path

    # The shipped policy: how far its first step from a human's targets goes is a property of
    # what it learned (the tiny test policy, from 3 demonstrations, pulls straight back to them).
    session = autonomy_session(pick_place, default_task_path("pick_place"))
    _run_policy(session, 20)
    ordinary = max(max_change(a, b, N_ARM)
                   for a, b in zip(session.actions[1:], session.actions[2:], strict=False))
    last_policy = session.actions[-1]
    operator = session.operator
    # The take-over arrives with the operator's first sample: that very step is theirs, and
    # the tick that hands over takes no longer than the control period (nothing waits).
    period = 1.0 / pick_place.control_hz
    started = time.perf_counter()
    session.intent("take_over", operator.controller(STILL, grip=0.0))
    assert time.perf_counter() - started < period
    assert session.runtime.control.source.value == "human:correction"
    assert session.state == "human:correction"
    assert session.controls()[-1] == ("policy:task", "human:correction", "takeover:button")
    taken = max_change(session.actions[-1], last_policy, N_ARM)
    for i in range(10):  # the operator engages and moves the arm a little
        session.tick(operator.controller([0.0, 0.002 * i, 0.0], grip=1.0))
    assert session.state == "human:correction"
    last_human = session.actions[-1]
    started = time.perf_counter()
    session.intent("hand_back", operator.controller([0.0, 0.018, 0.0], grip=0.0))
    assert time.perf_counter() - started < period
    assert session.state == "policy:task"
    assert session.controls()[-1] == ("human:correction", "policy:task", "manual")
    handed = max_change(session.actions[-1], last_human, N_ARM)
    # The policy continues from the targets the human left, never from its own old plan.
    annotation = session.mode.annotate(session.runtime.control)
    assert annotation.policy_proposal is not None
    np.testing.assert_allclose(session.actions[-1], annotation.policy_proposal)
    print(f"largest arm joint-target change: ordinary policy step {ordinary:.4f} rad, "
          f"take-over {taken:.4f} rad, hand-back {handed:.4f} rad")
    # At the take-over the arm's targets become where the arm IS: the change is the arm's
    # tracking lag behind the policy's last target (the arm stops, it does not leap), which is
    # about one ordinary step; at the hand-back it is the policy's first step from the human's
    # targets, an ordinary step.
    assert taken <= 2.0 * ordinary
    assert handed <= 2.0 * ordinary


def test_a_correction_hands_the_grasp_to_the_grasp_policy_and_records_its_steps_as_such(
        pick_place: Workcell, task_checkpoint: Path, tmp_path: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, tmp_path)
    assert session.mode.assist is not None  # the shipped grasp policy, for corrections
    _run_policy(session, 5)
    operator = session.operator
    session.intent("take_over", operator.controller(STILL, grip=0.0))
    session.tick(operator.controller(STILL, grip=0.0))
    task_version = session.mode.versions().policy_version
    session.intent("request_grasp", operator.controller(STILL, grip=0.0))
    assert session.controls()[-1] == ("human:correction", "correction+policy:grasp", "manual")
    # The segment names the grasp policy's version, not the task policy's.
    grasp_version = session.last_control().policies.policy_version
    assert grasp_version.startswith("grasp@") and task_version.startswith("task_pick_place@")
    parts = session.runtime.control.parts
    assert (parts.arm.value, parts.hand.value) == ("policy:grasp", "policy:grasp")
    for _ in range(30):
        session.tick(operator.controller(STILL, grip=0.0))
    # What ran is the grasp being executed, moving the arm (not a hold, nor the task policy).
    moved = max_change(session.actions[-1], session.actions[-30], N_ARM)
    assert moved > 0.01, moved
    # A take-over by button gives the correction back to the human, the grasp stopped.
    session.intent("take_over", operator.controller(STILL, grip=0.0))
    assert session.controls()[-1] == ("correction+policy:grasp", "human:correction",
                                      "takeover:button")
    assert session.mode.assist.grasp is None
    assert session.mode.versions().policy_version == task_version
    session.intent("hand_back", operator.controller(STILL, grip=0.0))
    assert session.state == "policy:task"
    session.end()
    closed = session.outlet.events(RecordingClosed)
    assert closed and closed[0].totals is not None
    _, steps_iter, _ = read_episode(closed[0].totals.path)
    sources = [s.control_source for s in steps_iter]
    assert sources.count("policy:grasp") == 31
    first_grasp = sources.index("policy:grasp")
    assert set(sources[first_grasp - 2:first_grasp]) == {"human:correction"}


def test_without_a_grasp_policy_a_correction_grasp_request_fails_with_the_reason(
        pick_place: Workcell, task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint)
    session.mode.assist = None
    _run_policy(session, 3)
    operator = session.operator
    session.intent("take_over", operator.controller(STILL, grip=0.0))
    session.intent("request_grasp", operator.controller(STILL, grip=0.0))
    assert session.controls()[-2:] == [
        ("human:correction", "correction+policy:grasp", "manual"),
        ("correction+policy:grasp", "human:correction", "failure:grasp_unavailable")]
    assert session.state == "human:correction"


def test_take_over_by_moving_the_clutched_device(pick_place: Workcell,
                                                 task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint)
    _run_policy(session, 3)
    operator = session.operator
    session.tick(operator.controller(STILL, grip=0.0))  # unclutched: wanders freely
    session.tick(operator.controller([0.2, 0.0, 0.0], grip=0.0))
    assert session.state == "policy:task"
    session.tick(operator.controller(STILL, grip=1.0))  # clutched: the anchor
    session.tick(operator.controller([0.03, 0.0, 0.0], grip=1.0))  # inside the deadzone
    assert session.state == "policy:task"
    session.tick(operator.controller([0.06, 0.0, 0.0], grip=1.0))
    assert session.state == "human:correction"
    assert session.controls()[-1][2] == "takeover:motion"


def test_every_step_records_the_policy_proposal_and_each_take_over_its_window(
        pick_place: Workcell, task_checkpoint: Path, tmp_path: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, tmp_path, pre_intervention_s=0.5)
    correct_once(session)
    closed = session.outlet.events(RecordingClosed)
    assert closed and closed[0].totals is not None
    _, steps_iter, events = read_episode(closed[0].totals.path)
    steps = list(steps_iter)
    sources = [s.control_source for s in steps]
    first_human = sources.index("human:correction")
    assert set(sources[:first_human]) == {"policy:task"}
    assert all(s.policy_proposal is not None for s in steps)  # the DAgger label, every step
    # Beside it the policy's uncertainty, on every step (the human's too), as its ensemble
    # disagreed then; the take-over's event names the one of the last step the policy drove.
    uncertainty = [s.policy_uncertainty for s in steps]
    assert all(u is not None and u >= 0 for u in uncertainty) and len(set(uncertainty)) > 1
    human = [s for s in steps if s.control_source == "human:correction"]
    assert len(human) == 9 and all(s.arm_source == s.hand_source == "human:correction"
                                   for s in human)
    # On the operator's steps the label is what the policy would have done instead.
    assert any(s.policy_proposal is not None and not np.allclose(s.policy_proposal, s.action)
               for s in human)
    assert all(s.policy_version and s.policy_version.startswith("task_pick_place@")
               for s in steps)
    takeovers = [e for e in events if e.kind == EventKind.TAKEOVER]
    assert len(takeovers) == 1
    payload = takeovers[0].payload
    assert payload["step"] == first_human == takeovers[0].episode_step
    assert payload["uncertainty"] == pytest.approx(uncertainty[first_human - 1])
    assert payload["window_start_step"] == first_human - 10  # 0.5 s at 20 Hz
    assert payload["trigger"] == "takeover:button" and payload["window_s"] == 0.5

    # The LeRobot export: who acted, the window before the take-over, the policy's action.
    root = tmp_path / "lerobot"
    export_lerobot([closed[0].totals.path], root, include_points=False)
    frames = pq.read_table(root / "data" / "chunk-000" / "file-000.parquet").to_pydict()
    flags = [bool(v) for v in frames["intervention"]]
    assert flags == [s == "human:correction" for s in sources]
    window = [bool(v) for v in frames["pre_intervention"]]
    assert window == [first_human - 10 <= i < first_human for i in range(len(steps))]
    label = steps[first_human].policy_proposal
    assert label is not None
    np.testing.assert_allclose(np.asarray(frames["policy_proposal"][first_human]), label,
                               rtol=1e-6, atol=1e-6)

    # ManiSkill's and rerun's exports carry the window and the uncertainty too.
    h5 = export_maniskill([closed[0].totals.path], tmp_path / "maniskill" / "autonomy.h5").h5_path
    with h5py.File(h5) as f:
        provenance = f["traj_0"]["tandem"]
        assert [bool(v) for v in provenance["pre_intervention"][()]] == window
        np.testing.assert_allclose(provenance["policy_uncertainty"][()], uncertainty, rtol=1e-6)
    rrd = export_rerun(closed[0].totals.path, tmp_path / "autonomy.rrd")
    printed = subprocess.run([Path(sys.executable).parent / "rerun", "rrd", "print", rrd],
                             capture_output=True, text=True, timeout=120, check=True).stdout
    rows: dict[str, int] = {}
    for n, entity in re.findall(r"with (\d+) rows \([^)]*\) - (\S+)", printed):
        rows[entity] = rows.get(entity, 0) + int(n)
    assert rows["/provenance/pre_intervention"] == rows["/provenance/policy_uncertainty"] == len(
        steps)


def test_an_operator_who_never_corrects_fails_the_episode_after_the_documented_time(
        pick_place: Workcell, task_checkpoint: Path) -> None:
    session = autonomy_session(pick_place, task_checkpoint, no_correction_s=1.0,
                               no_progress_s=0.5, progress_m=10.0)
    for _ in range(15):
        session.tick()
    assert session.state == "hold:correction"  # handed over to nobody: the robot holds
    assert [c[2] for c in session.controls()[1:3]] == ["failure:no_progress",
                                                       "failure:no_input"]
    held = session.actions[-1]
    for _ in range(25):
        session.tick()
    ended = session.outlet.events(EpisodeEnded)
    assert [(e.outcome, e.reason) for e in ended] == [("failed", "no_correction")]
    np.testing.assert_allclose(session.actions[-1], held)


@pytest.mark.slow
def test_the_task_policy_hands_its_grasp_to_the_grasp_policy_and_carries_it(
        pick_place: Workcell, tmp_path: Path) -> None:
    """The shipped task policy on a tuning seed: its closure head asks to close near the object,
    the grasp policy grasps and lifts, the task policy carries with the hand held and opens it
    over the box; every step is the task policy's authority (no correction), and the parts name
    the grasp policy where it drove."""
    import torch

    from policies.task.checkpoint import default_task_path
    from protocol.vocabulary import is_correction_step

    torch.manual_seed(0)  # the grasp planner's CVAE samples: the same plan on every run
    session = autonomy_session(pick_place, default_task_path("pick_place"), tmp_path,
                               seed=21013, detectors=False,
                               grasp_handoff=True)
    assert session.mode.handoff is not None
    operator = session.operator
    for _ in range(500):
        session.tick(operator.controller(STILL, grip=0.0))  # supervising, not driving
        if session.outlet.events(EpisodeEnded):
            break
    controls = session.controls()
    assert controls[:4] == [
        ("hold", "policy:task", "manual"),
        ("policy:task", "policy:task>policy:grasp", "switcher"),
        ("policy:task>policy:grasp", "policy:task+grasp_held", "manual"),
        ("policy:task+grasp_held", "policy:task", "manual")], controls
    assert session.outlet.events(EpisodeEnded)[0].outcome == "succeeded"
    session.end()
    closed = session.outlet.events(RecordingClosed)
    _, steps_iter, _ = read_episode(closed[0].totals.path)
    steps = list(steps_iter)
    assert {s.control_source for s in steps} == {"policy:task"}
    assert not any(is_correction_step("autonomy", s.control_source) for s in steps)
    parts = [s.part_sources for s in steps]
    grasping = parts.index(("policy:grasp", "policy:grasp"))
    held = parts.index(("policy:task", "policy:grasp"))
    assert 0 < grasping < held < parts.index(("policy:task", "policy:task"), held)
    # The grasp's segment names the grasp policy's version, the carry's the task policy's.
    changes = session.outlet.controls()
    assert changes[1].policies.policy_version.startswith("grasp@")
    assert changes[2].policies.policy_version.startswith("task")


@pytest.mark.slow
def test_a_grasp_that_did_not_lift_is_handed_over_again_at_once(pick_place: Workcell,
                                                                tmp_path: Path) -> None:
    """Tuning seed 21011 (`convex_hull_03`, a flat hull the grasp policy fails to lift from the
    task policy's approach): after each failed lift the mode hands the grasp over again on the
    next step, with the task policy's hand open, up to the episode's attempts."""
    import torch

    from policies.task.checkpoint import default_task_path

    torch.manual_seed(0)
    session = autonomy_session(pick_place, default_task_path("pick_place"), tmp_path,
                               seed=21011, detectors=False,
                               grasp_handoff=True)
    assert session.mode.handoff is not None
    attempts = session.mode.handoff.config.max_attempts
    operator = session.operator
    for _ in range(600):
        session.tick(operator.controller(STILL, grip=0.0))
        if session.outlet.events(EpisodeEnded) or session.mode.handoff.attempts == attempts:
            break
    changes = session.outlet.controls()
    failed = [n for n, c in enumerate(changes) if c.trigger == "failure:not_lifted"]
    regrasps = [n + 1 for n in failed if n + 1 < len(changes)]
    assert regrasps, session.controls()  # a lift failed with attempts left
    for n in regrasps:
        before, regrasp = changes[n - 1], changes[n]
        assert before.state.value == "policy:task"
        assert (regrasp.state.value, regrasp.trigger) == ("policy:task>policy:grasp",
                                                         "switcher"), session.controls()
        assert regrasp.step is not None and before.step is not None
        assert regrasp.step - before.step <= 1
