"""SessionRuntime in assist-manual with the real simulator and the heuristic grasp planner (no
trained grasp checkpoint ships yet; the same steppable controller runs the CVAE planner)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from policies.grasp.hand_pose import HandPose
from protocol import Limits
from protocol.vocabulary import EventKind
from server.worker.assist.controller import AssistController
from server.worker.assist.planner import GraspPlanner, HeuristicGraspPlanner, PlannedGrasp
from server.worker.build import build_runtime
from server.worker.events import RecordingClosed
from server.worker.mailbox import MailboxBatch
from server.worker.messages import Command, OperatorPresence, WorkerConfig
from server.worker.modes import AssistedMode
from server.worker.runtime import SessionRuntime
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Collector, Operator

STILL = [0.0, 0.0, 0.0]


@pytest.fixture(scope="module")
def workcell() -> Iterator[Workcell]:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


class GraspAboveTheObject(HeuristicGraspPlanner):
    """The heuristic's top-down grasp raised 15 cm: the hand closes on air, so the grasp fails
    for certain. The heuristic's own grasp is planned on a cloud with fresh depth noise every
    run (a session's camera is not seeded), so whether it lifts seed 2's box varies: it lifted
    it once in CI, where this test had counted on it failing."""

    version = "test:above_the_object"

    def plan(self, points: np.ndarray, operator_palm: np.ndarray, arm_q: np.ndarray
             ) -> PlannedGrasp:
        planned = super().plan(points, operator_palm, arm_q)
        wrist = planned.grasp.wrist.copy()
        wrist[2, 3] += 0.15
        return PlannedGrasp(HandPose(wrist, planned.grasp.fingers), planned.seconds, {})


def make_runtime(workcell: Workcell, tmp_path: Path | None, seed: int = 2,
                 planner: GraspPlanner | None = None,
                 ) -> tuple[SessionRuntime, Collector, Operator]:
    outlet = Collector()
    config = WorkerConfig(session_id="assist", task="pick_place", robot="xarm7_ability",
                          mode="assist-manual", seed=seed, limits=Limits(),
                          episode_time_limit_s=60.0,
                          recordings_dir=str(tmp_path) if tmp_path is not None else None,
                          record_points=64)
    mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
    runtime = build_runtime(config, workcell, mapper, outlet,
                            assist=AssistController(workcell.spec,
                                                    planner or HeuristicGraspPlanner()))
    runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                              commands=[Command("start", 1)]))
    operator = Operator()
    for _ in range(3):
        runtime.tick(MailboxBatch(operator.controller(STILL)))
    return runtime, outlet, operator


def request_grasp(runtime: SessionRuntime, operator: Operator, **sample: Any) -> None:
    runtime.tick(MailboxBatch(operator.controller(STILL, **sample),
                              intents=[operator.intent("request_grasp")]))


def controls(outlet: Collector) -> list[tuple[str, str]]:
    return [(e.source.value, e.trigger) for e in outlet.controls()]


def test_a_failed_grasp_is_recorded_human_policy_human(workcell, tmp_path) -> None:
    from storage.recording import read_episode

    runtime, outlet, operator = make_runtime(workcell, tmp_path, planner=GraspAboveTheObject())
    request_grasp(runtime, operator)
    assert runtime.control.source == "policy:grasp"
    start_arm = runtime.scene.obs.arm_q.copy()
    for _ in range(150):
        runtime.tick(MailboxBatch(operator.controller(STILL)))
        if runtime.control.source != "policy:grasp":
            break
    # The hand closed on air: a failure with its reason.
    assert (runtime.control.source, runtime.control.trigger) == ("human", "failure:not_lifted")
    assert np.abs(runtime.scene.obs.arm_q - start_arm).max() > 0.1  # the policy moved the arm
    # Control went back without a jump: the arm stays where the policy left it.
    left = runtime.scene.obs.ee_pose[:3].copy()
    for _ in range(5):
        runtime.tick(MailboxBatch(operator.controller(STILL, grip=0.0)))
    assert np.abs(runtime.scene.obs.ee_pose[:3] - left).max() < 0.01
    runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
    runtime.join_recordings()
    totals = outlet.events(RecordingClosed)[0].totals
    assert totals is not None
    _, steps, events = read_episode(totals.path)
    steps = list(steps)
    sources = [s.control_source for s in steps]
    first_policy = sources.index("policy:grasp")
    back = first_policy + sources[first_policy:].index("human")
    assert set(sources[1:first_policy]) == {"human"}
    assert set(sources[first_policy:back]) == {"policy:grasp"}
    assert steps[first_policy].trigger == "manual"
    assert steps[back].trigger == "failure:not_lifted"
    grasp_steps = steps[first_policy:back]
    assert all(s.policy_proposal is not None and s.policy_proposal.shape == (13,)
               for s in grasp_steps)  # palm xyz + wxyz + 6 finger targets
    assert all(s.policy_version == "test:above_the_object" for s in steps)
    assert all(s.policy_proposal is None for s in steps[back:])
    kinds = [e.kind for e in events]
    assert kinds.count(EventKind.CONTROL) >= 3
    handover = outlet.controls()[1]
    assert handover.source == "policy:grasp" and handover.hand_over is not None
    assert handover.hand_over.grasp is not None and len(handover.hand_over.grasp) == 13
    assert handover.hand_over.plan_ms < 50.0  # well inside one 20 Hz control period
    assert len(handover.payload()["grasp"]) == 13  # as the wire and the index see it


def test_take_over_button_returns_control_at_once(workcell) -> None:
    runtime, outlet, operator = make_runtime(workcell, None)
    request_grasp(runtime, operator)
    for _ in range(10):
        runtime.tick(MailboxBatch(operator.controller(STILL)))
    assert runtime.control.source == "policy:grasp"
    runtime.tick(MailboxBatch(operator.controller(STILL, grip=0.0),
                              intents=[operator.intent("take_over")]))
    assert (runtime.control.source, runtime.control.trigger) == ("human", "takeover:button")
    assert isinstance(runtime.mode, AssistedMode) and runtime.mode.assist.grasp is None
    np.testing.assert_allclose(runtime.mapper.hold()[:7], runtime.scene.obs.arm_q, atol=0.05)
    assert controls(outlet)[-1] == ("human", "takeover:button")


def test_moving_the_clutched_controller_takes_over(workcell) -> None:
    runtime, _, operator = make_runtime(workcell, None)
    request_grasp(runtime, operator, grip=1.0)
    for i in range(5):  # small tremor: below the threshold
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.002 * i, 0.0])))
    assert runtime.control.source == "policy:grasp"
    for i in range(10):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.01 * i, 0.0])))
    assert (runtime.control.source, runtime.control.trigger) == ("human", "takeover:motion")
    # Moving the device without the clutch during a grasp does not take over.
    request_grasp(runtime, operator, grip=0.0)
    for i in range(10):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.02 * i, 0.0], grip=0.0)))
    assert runtime.control.source == "policy:grasp"


def test_intents_that_mean_nothing_now_are_answered(workcell) -> None:
    from server.worker.messages import OperatorNotice

    runtime, outlet, operator = make_runtime(workcell, None)
    runtime.tick(MailboxBatch(operator.controller(STILL), intents=[operator.intent("take_over")]))
    notices = [m for m in outlet.messages if isinstance(m, OperatorNotice)]
    assert notices and notices[-1].code == "not_now"
    assert runtime.control.source == "human"
