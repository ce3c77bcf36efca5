"""Per-part provenance in the worker: a mode says who produces the arm's and the hand's
commands per arbiter state (`ControlMode.part_sources`); the control events announce them
where they differ from the overall source, and every recorded step carries them. Teleop and
the assisted modes keep one source for the whole robot: nothing they record or send changes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from protocol import ControlSource, Limits
from server.arbiter import ControlState, Signal, Transition
from server.worker.build import build_runtime
from server.worker.control import SessionControl
from server.worker.events import ControlChanged, ControlStamp, EpisodeStarted, PartSources
from server.worker.mailbox import MailboxBatch
from server.worker.messages import Command, OperatorPresence, WorkerConfig
from server.worker.modes import AssistManualMode, TeleopMode
from server.worker.recording import StepAnnotation, step_record
from server.worker.scene import Capture, Scene
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from storage.recording import read_events, read_recording_info
from storage.recording.provenance import read_provenance
from tests.server.worker.session_io import Collector, Operator

H, P, HOLD = ControlSource.HUMAN, ControlSource.POLICY_HAND, ControlSource.HOLD


def split_hand(self: TeleopMode, state: ControlState) -> PartSources:
    """The copilot's split, on teleop's table: whatever the arm does, the hand is the hand
    policy's while the human drives."""
    return PartSources(H, P) if state == ControlState.HUMAN else PartSources.whole(HOLD)


def test_the_modes_of_today_keep_one_source_for_the_whole_robot() -> None:
    for state in ControlState:
        for mode in (TeleopMode, AssistManualMode):
            parts = mode.part_sources(None, state)  # type: ignore[arg-type]
            assert parts.arm == parts.hand, (mode, state)
    assert TeleopMode.part_sources(None, ControlState.GRASP_HELD) == PartSources.whole(H)  # type: ignore[arg-type]


def test_payloads_name_the_parts_only_where_they_differ() -> None:
    stamp = ControlStamp(HOLD, "failure:no_input", 0.0)
    assert stamp.payload() == {"source": "hold", "trigger": "failure:no_input", "sim_time": 0.0}
    assert ControlStamp(HOLD, "failure:no_input", 0.0, PartSources(HOLD, P)).payload() == {
        "source": "hold", "trigger": "failure:no_input", "sim_time": 0.0,
        "arm_source": "hold", "hand_source": "policy:hand"}
    change = ControlChanged(
        episode=0, step=4, source=H, trigger="manual", previous=HOLD, signal=Signal.INPUT_FRESH,
        sim_time=0.2, state=ControlState.HUMAN, previous_state=ControlState.HOLD, policies=None,
        hand_over=None, wall_time=0.0, parts=PartSources(H, P))
    assert change.payload()["arm_source"] == "human"
    assert change.payload()["hand_source"] == "policy:hand"
    whole = ControlChanged(
        episode=0, step=4, source=H, trigger="manual", previous=HOLD, signal=Signal.INPUT_FRESH,
        sim_time=0.2, state=ControlState.HUMAN, previous_state=ControlState.HOLD, policies=None,
        hand_over=None, wall_time=0.0, parts=PartSources.whole(H))
    assert "arm_source" not in whole.payload() and whole.part_sources == PartSources(H, H)


def test_session_control_renews_the_parts_at_every_transition(
        pick_place: Workcell, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(TeleopMode, "part_sources", split_hand)
    scene = Scene(pick_place, policy_points=64)
    scene.reset(2, {})
    mode = TeleopMode(TeleopMapper(pick_place.spec, 1.0 / pick_place.control_hz), scene)
    announced: list[tuple[str, PartSources]] = []
    control: SessionControl

    def announce(transition: Transition, _: object) -> None:
        announced.append((transition.target.value, control.parts))

    control = SessionControl(mode, announce)
    assert control.parts == PartSources.whole(HOLD)
    control.judge_input(Signal.INPUT_FRESH)
    control.judge_input(Signal.INPUT_STALE)
    assert announced == [("human", PartSources(H, P)), ("hold", PartSources.whole(HOLD))]
    control.judge_input(Signal.INPUT_FRESH)
    control.restart()
    assert control.parts == PartSources.whole(HOLD)


def test_step_record_takes_the_parts(pick_place: Workcell) -> None:
    scene = Scene(pick_place, policy_points=64)
    scene.reset(2, {})
    obs = scene.obs
    kwargs = {"episode_step": 0, "before": obs, "action": np.zeros(len(obs.qpos)),
              "source": H, "trigger": "manual", "applied": None,
              "annotation": StepAnnotation(), "latency_ms": None, "captured": Capture()}
    whole = step_record(**kwargs)  # type: ignore[arg-type]
    assert (whole.control_source, whole.arm_source, whole.hand_source) == (
        "human", "human", "human")
    split = step_record(**kwargs, parts=PartSources(H, P))  # type: ignore[arg-type]
    assert (split.control_source, split.arm_source, split.hand_source) == (
        "human", "human", "policy:hand")


def _run(workcell: Workcell, tmp_path: Path) -> tuple[Collector, str]:
    outlet = Collector()
    config = WorkerConfig(session_id="parts", task="pick_place", robot="xarm7_ability",
                          mode="teleop", seed=3, limits=Limits(), episode_time_limit_s=60.0,
                          recordings_dir=str(tmp_path), record_points=0)
    runtime = build_runtime(config, workcell,
                            TeleopMapper(workcell.spec, 1.0 / workcell.control_hz), outlet)
    runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                              commands=[Command("start", 1)]))
    operator = Operator()
    for i in range(5):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.002 * i, 0.0])))
    runtime.tick(MailboxBatch(operator.controller([0.0, 0.0, 0.0], age_s=1.0)))  # stale: hold
    runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
    runtime.join_recordings()
    (started,) = outlet.events(EpisodeStarted)
    assert started.recording is not None
    return outlet, started.recording


def test_a_split_mode_records_and_announces_its_parts(
        pick_place: Workcell, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(TeleopMode, "part_sources", split_hand)
    outlet, path = _run(pick_place, tmp_path)
    changes = [e for e in outlet.events(ControlChanged) if e.signal != Signal.EPISODE_OVER]
    assert [(e.step, e.source, e.part_sources) for e in changes] == [
        (1, H, PartSources(H, P)), (6, HOLD, PartSources.whole(HOLD))]
    recorded = read_provenance(path)
    assert [(r.source, r.arm_source, r.hand_source, r.start_step, r.end_step)
            for r in recorded.runs] == [("hold", "hold", "hold", 0, 1),
                                        ("human", "human", "policy:hand", 1, 6),
                                        ("hold", "hold", "hold", 6, 7)]
    # The recording's control events say it too, where the parts differ.
    payloads = [e.payload for e in read_events(path, kind="control")]
    assert [(p["source"], p.get("hand_source")) for p in payloads][:2] == [
        ("human", "policy:hand"), ("hold", None)]
    assert read_recording_info(path).step_count == 7


def test_teleop_records_one_source_for_the_whole_robot(pick_place: Workcell,
                                                       tmp_path: Path) -> None:
    outlet, path = _run(pick_place, tmp_path)
    recorded = read_provenance(path)
    assert all(r.arm_source == r.hand_source == r.source for r in recorded.runs)
    assert all("arm_source" not in e.payload() for e in outlet.events(ControlChanged))
