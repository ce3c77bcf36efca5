"""SessionRuntime in-process with the real simulator: what one control step does, step by step."""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from protocol import Limits, Pose
from protocol.vocabulary import EventKind
from server.worker.build import build_runtime
from server.worker.events import (
    EpisodeEnded,
    EpisodeStarted,
    RecordingClosed,
)
from server.worker.mailbox import MailboxBatch
from server.worker.messages import (
    Command,
    CommandResult,
    OperatorNotice,
    OperatorPresence,
    OperatorSample,
    WorkerConfig,
)
from server.worker.runtime import SessionRuntime
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from tests.server.worker.session_io import Collector, Operator


@pytest.fixture(scope="module")
def workcell() -> Iterator[Workcell]:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


@pytest.fixture(scope="module")
def mapper(workcell: Workcell) -> TeleopMapper:
    return TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)


def make_runtime(workcell: Workcell, mapper: TeleopMapper, tmp_path: Path | None, **config: Any
                 ) -> tuple[SessionRuntime, Collector]:
    outlet = Collector()
    settings = {"session_id": "test", "task": "pick_place", "robot": "xarm7_ability",
                "mode": "teleop", "seed": 3, "limits": Limits(), "episode_time_limit_s": 60.0,
                "recordings_dir": str(tmp_path) if tmp_path is not None else None,
                "record_points": 32, **config}
    runtime = build_runtime(WorkerConfig(**settings), workcell, mapper, outlet)
    runtime.tick(MailboxBatch(None, presence=[OperatorPresence(True, connection_id=1)],
                              commands=[Command("start", 1)]))
    return runtime, outlet


def ee(runtime: SessionRuntime) -> np.ndarray:
    return runtime.scene.obs.ee_pose[:3].copy()


def test_start_begins_episode_zero_with_the_session_seed(workcell, mapper) -> None:
    _, outlet = make_runtime(workcell, mapper, None)
    start = outlet.events(EpisodeStarted)
    assert [(e.episode, e.seed, e.episode_id) for e in start] == [(0, 3, "test-0000")]
    assert start[0].control.payload() == {"source": "hold", "trigger": "failure:no_input",
                                          "sim_time": 0.0}
    assert any(isinstance(m, CommandResult) and m.ok for m in outlet.messages)


def test_the_clutch_moves_the_arm_and_release_freezes_it(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    start = ee(runtime)
    for i in range(40):  # up 8 cm in the y-up tracking frame = +z in the robot base frame
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.002 * i, 0.0])))
    for _ in range(10):  # the same (latest) sample again: the arm settles on the target
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.078, 0.0])))
    moved = ee(runtime) - start
    assert moved[2] == pytest.approx(0.078, abs=0.01)
    assert np.abs(moved[:2]).max() < 0.01
    state = outlet.last_state()
    assert state.control.source == "human" and state.clutch is True
    assert state.echo_seq == operator.seq and state.timing.input_age_ms is not None
    # Release the grip and move the device: the arm stays.
    held = ee(runtime)
    for i in range(15):
        runtime.tick(MailboxBatch(operator.controller([0.1, 0.0, 0.1 * i], grip=0.0)))
    assert np.abs(ee(runtime) - held).max() < 3e-3
    assert outlet.last_state().clutch is False


def test_stale_input_and_disconnect_hold_the_robot(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    for i in range(10):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.003 * i, 0.0])))
    assert runtime.control.source == "human"
    old = operator.controller([0.0, 0.3, 0.0], age_s=0.25)  # older than stale_input_ms
    before = runtime.mapper.hold()
    runtime.tick(MailboxBatch(old))
    assert (runtime.control.source, runtime.control.trigger) == ("hold", "failure:stale_input")
    np.testing.assert_array_equal(runtime.mapper.hold(), before)  # the command did not change
    assert outlet.last_state().echo_seq is None and not runtime.mapper.clutch_engaged
    runtime.tick(MailboxBatch(operator.controller([0.0, 0.3, 0.0]),
                              presence=[OperatorPresence(False, connection_id=1)]))
    assert runtime.control.trigger == "failure:operator_disconnected"
    controls = [e.trigger for e in outlet.controls()]
    assert controls == ["manual", "failure:stale_input", "failure:operator_disconnected"]


def test_input_comes_back_without_a_jump(workcell, mapper) -> None:
    runtime, _ = make_runtime(workcell, mapper, None)
    operator = Operator()
    for i in range(10):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.003 * i, 0.0])))
    for _ in range(5):
        runtime.tick(MailboxBatch(None, presence=[]))  # the sample ages: stale -> hold
    runtime.tick(MailboxBatch(operator.controller([0.0, 0.027, 0.0], age_s=1.0)))
    held = ee(runtime)
    # The operator's hand is 20 cm elsewhere when input returns: the clutch re-anchors there.
    for _ in range(5):
        runtime.tick(MailboxBatch(operator.controller([0.2, 0.2, 0.2])))
    assert runtime.control.source == "human"
    assert np.abs(ee(runtime) - held).max() < 5e-3


def test_latency_is_measured_at_the_first_actuation_of_each_sample(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    sample = operator.controller([0.0, 0.0, 0.0])
    runtime.tick(MailboxBatch(sample))
    first = outlet.last_state().timing
    runtime.tick(MailboxBatch(sample))
    second = outlet.last_state().timing
    assert first.latency_ms is not None and first.latency_ms >= 0
    assert second.latency_ms is None  # nothing new was actuated
    assert second.input_age_ms > first.input_age_ms
    assert runtime.report().latency_ms_p50 == pytest.approx(first.latency_ms)


def test_intents_end_and_start_episodes(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    runtime.tick(MailboxBatch(operator.controller([0, 0, 0]), intents=[operator.intent("reset")]))
    runtime.tick(MailboxBatch(None, intents=[operator.intent("end_episode")]))
    runtime.tick(MailboxBatch(None, intents=[operator.intent("mark_success")]))  # none running
    runtime.tick(MailboxBatch(None, intents=[operator.intent("reset")]))
    runtime.tick(MailboxBatch(None, intents=[operator.intent("mark_success"),
                                             operator.intent("take_over")]))
    ends = [(e.episode, e.outcome, e.reason) for e in outlet.events(EpisodeEnded)]
    assert ends == [(0, "aborted", "reset"), (1, "aborted", "operator_end"),
                    (2, "succeeded", "operator_mark")]
    starts = [(e.episode, e.seed) for e in outlet.events(EpisodeStarted)]
    assert starts == [(0, 3), (1, 4), (2, 5)]
    notices = [m.code for m in outlet.messages if isinstance(m, OperatorNotice)]
    assert notices == ["no_episode", "not_available"]


def test_pause_freezes_the_simulation(workcell, mapper) -> None:
    runtime, _ = make_runtime(workcell, mapper, None)
    runtime.tick(MailboxBatch(None))
    runtime.tick(MailboxBatch(None, commands=[Command("pause", 2)]))
    paused_at = runtime.scene.obs.step
    for _ in range(3):
        runtime.tick(MailboxBatch(None))
    assert runtime.scene.obs.step == paused_at
    assert runtime.control.trigger == "manual"
    runtime.tick(MailboxBatch(None, commands=[Command("resume", 3)]))
    assert runtime.scene.obs.step == paused_at + 1


def test_the_time_limit_fails_the_episode(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None, episode_time_limit_s=0.25)
    for _ in range(8):
        runtime.tick(MailboxBatch(None))
    ends = outlet.events(EpisodeEnded)
    assert [(e.outcome, e.reason, e.steps) for e in ends] == [("failed", "timeout", 5)]
    assert runtime.scene.obs.step == 5  # nothing steps between episodes


def test_every_step_is_recorded_with_its_provenance(workcell, mapper, tmp_path) -> None:
    from storage.recording import read_episode

    runtime, outlet = make_runtime(workcell, mapper, tmp_path)
    operator = Operator()
    for i in range(6):  # after the start tick's step, which had no input yet: a hold
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.002 * i, 0.0], trigger=0.5)))
    runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
    runtime.join_recordings()
    closed = outlet.events(RecordingClosed)
    totals = closed[0].totals if closed else None
    assert closed[0].error is None and totals is not None and totals.steps_written == 7
    meta, steps, events = read_episode(totals.path)
    steps = list(steps)
    assert meta.seed == 3 and meta.task == "pick_place" and meta.episode_id == "test-0000"
    assert [s.control_source for s in steps] == ["hold"] + ["human"] * 6
    assert steps[0].trigger == "failure:no_input" and steps[1].trigger == "manual"
    assert [s.operator_seq for s in steps] == [None, 1, 2, 3, 4, 5, 6]
    assert all(s.latency_ms is not None for s in steps[1:])
    assert steps[3].operator_input["trigger"] == 0.5 and steps[3].points.shape == (32, 3)
    assert steps[2].env_state
    kinds = [e.kind for e in (events if isinstance(events, list) else list(events))]
    assert EventKind.CONTROL in kinds


def test_a_hand_tracked_with_low_confidence_holds_the_robot(workcell, mapper) -> None:
    from protocol import HandInput

    runtime, _ = make_runtime(workcell, mapper, None)
    keypoints = [[0.0, 0.0, 0.0]] * 21  # never retargeted: the confidence check comes first
    lost = HandInput(seq=1, t=0.0, wrist=Pose(p=[0, 0, 0]), keypoints=keypoints, confidence=0.1)
    runtime.tick(MailboxBatch(OperatorSample(lost, time.monotonic())))
    assert (runtime.control.source, runtime.control.trigger) == ("hold", "failure:tracking_lost")


def test_an_object_the_camera_cannot_see_is_recorded_without_points(tmp_path) -> None:
    """A hidden object (e.g. inside a closed hand) is a normal scene state, not a worker crash."""
    from sim.pointcloud import CameraSpec, PointCloudError
    from storage.recording import read_episode

    # A camera looking at the sky sees no point of the object, through the real point-cloud code.
    sky = CameraSpec(eye=(0.0, 0.0, 1.0), target=(0.0, 0.0, 2.0))
    blind = Workcell("pick_place", camera_spec=sky)
    try:
        blind.reset(seed=3)
        with pytest.raises(PointCloudError):
            blind.object_points(32)
        mapper = TeleopMapper(blind.spec, 1.0 / blind.control_hz)
        runtime, outlet = make_runtime(blind, mapper, tmp_path)
        operator = Operator()
        for i in range(3):
            runtime.tick(MailboxBatch(operator.controller([0.0, 0.002 * i, 0.0])))
        runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
        runtime.join_recordings()
        closed = outlet.events(RecordingClosed)
        totals = closed[0].totals if closed else None
        assert closed[0].error is None and totals is not None
        _, steps, _ = read_episode(totals.path)
        steps = list(steps)
        assert len(steps) == 4 and all(s.points is None for s in steps)
        assert [s.control_source for s in steps] == ["hold", "human", "human", "human"]
    finally:
        blind.close()


def test_a_held_out_session_draws_every_episode_from_the_held_out_split(workcell, mapper) -> None:
    from sim.objects.catalog import get_object

    runtime, outlet = make_runtime(workcell, mapper, None, object_split="held_out")
    operator = Operator()
    for _ in range(2):
        runtime.tick(MailboxBatch(None, intents=[operator.intent("reset")]))
    # A reset that names its own object replaces the session's split instead of mixing with it.
    runtime.tick(MailboxBatch(None, commands=[
        Command("reset", 7, options={"object_id": "cylinder_00"})]))
    starts = outlet.events(EpisodeStarted)
    assert [e.reset_options for e in starts] == [{"object_split": "held_out"}] * 3 + [
        {"object_id": "cylinder_00"}]
    held_out = [get_object(e.target_object).split for e in starts[:3]]
    assert held_out == ["held_out"] * 3
    assert starts[3].target_object == "cylinder_00"


def test_a_jittered_session_records_where_its_camera_was_each_episode(workcell, mapper,
                                                                     tmp_path) -> None:
    from storage.recording import read_episode

    runtime, outlet = make_runtime(workcell, mapper, tmp_path, camera_jitter=0.1)
    operator = Operator()
    runtime.tick(MailboxBatch(operator.controller([0.0, 0.0, 0.0])))
    runtime.tick(MailboxBatch(None, intents=[operator.intent("reset")]))
    # A reset naming an object replaces the split, not the camera jitter.
    runtime.tick(MailboxBatch(None, commands=[
        Command("reset", 7, options={"object_id": "cylinder_00"})]))
    runtime.tick(MailboxBatch(None, commands=[Command("end", 9)]))
    runtime.join_recordings()
    starts = outlet.events(EpisodeStarted)
    assert [e.reset_options for e in starts] == [
        {"camera_jitter": 0.1}, {"camera_jitter": 0.1},
        {"object_id": "cylinder_00", "camera_jitter": 0.1}]
    paths = [e.totals.path for e in outlet.events(RecordingClosed) if e.totals is not None]
    cameras = [read_episode(p)[0].extra["camera"] for p in paths]
    assert len(cameras) == 3 and len({tuple(c["eye"]) for c in cameras}) == 3
    mount = np.array([0.965, 0.0, 0.55])  # the camera's mount in the base frame
    assert all(0 < np.abs(np.asarray(c["eye"]) - mount).max() <= 0.1 for c in cameras)
