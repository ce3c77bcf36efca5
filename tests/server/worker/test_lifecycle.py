"""EpisodeLifecycle on the real simulator: episodes numbered and seeded, their recordings opened,
written and closed off the loop, their start and end reported as typed events."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from protocol import ControlSource, Limits
from protocol.vocabulary import EventKind
from server.worker.episode import EpisodeResets
from server.worker.events import (
    ControlStamp,
    EpisodeEnded,
    EpisodeStarted,
    PolicyVersions,
    RecordingClosed,
)
from server.worker.lifecycle import EpisodeLifecycle
from server.worker.messages import OperatorNotice, WorkerConfig
from server.worker.recording import StepAnnotation
from server.worker.scene import Scene
from sim.errors import SimError
from sim.workcell import Workcell
from tests.server.worker.session_io import Collector

HOLD = ControlStamp(ControlSource.HOLD, "failure:no_input", 0.0)


def lifecycle(cell: Workcell, recordings: Path | None, **config: object
              ) -> tuple[EpisodeLifecycle, Collector]:
    settings: dict[str, object] = {
        "session_id": "life", "task": "pick_place", "robot": "xarm7_ability", "mode": "teleop",
        "seed": 10, "limits": Limits(), "episode_time_limit_s": 60.0,
        "recordings_dir": str(recordings) if recordings is not None else None,
        "record_points": 16, **config}
    worker_config = WorkerConfig(**settings)  # type: ignore[arg-type]
    resets = EpisodeResets.of(worker_config)
    scene = Scene(cell)
    scene.reset(resets.seed_for(0), resets.options())  # the build step's first reset
    outlet = Collector()
    return EpisodeLifecycle(worker_config, scene, resets, outlet), outlet


def test_episodes_are_numbered_seeded_recorded_and_reported(pick_place: Workcell,
                                                            tmp_path: Path) -> None:
    from storage.recording import read_episode

    life, outlet = lifecycle(pick_place, tmp_path)
    first = life.begin(reset=False, seed=None, options=life.resets.options(), device="sim")
    assert (first.index, first.seed) == (0, 10) and life.running is first
    life.capture()
    assert life.scene.captured.points is not None and life.scene.captured.points.shape == (16, 3)
    started = life.started(HOLD, PolicyVersions("grasp@1", None))
    assert isinstance(started, EpisodeStarted)
    assert (started.episode_id, started.seed, started.step) == ("life-0000", 10, 0)
    assert started.recording == str(tmp_path / "life-0000.mcap") and started.control == HOLD
    before = life.scene.obs
    action = np.concatenate([before.arm_q, before.hand_q])
    life.scene.step(action)
    life.record_step(before, action, source=ControlSource.HOLD, trigger="failure:no_input",
                     applied=None, annotation=StepAnnotation(switch_prob=0.25),
                     latency_ms=None)
    first.steps += 1
    life.record_event(EventKind.INTENT, {"intent": "reset", "seq": 3, "source": None})
    assert life.end("aborted", "reset") and not life.end("aborted", "reset")  # once only
    assert life.running is None and life.episode is first and life.recording is None
    second = life.begin(reset=True, seed=None, options=life.resets.options(), device="sim")
    assert (second.index, second.seed) == (1, 11)
    assert life.end("failed", "timeout")
    life.join()
    ended = outlet.events(EpisodeEnded)
    assert [(e.episode, e.outcome, e.reason, e.steps) for e in ended] == [
        (0, "aborted", "reset", 1), (1, "failed", "timeout", 0)]
    closed = sorted(outlet.events(RecordingClosed), key=lambda e: e.episode)
    assert [(e.episode, e.error) for e in closed] == [(0, None), (1, None)]
    totals = closed[0].totals
    assert totals is not None and totals.steps_written == 1
    meta, steps, events = read_episode(totals.path)
    assert (meta.episode_id, meta.seed, meta.device) == ("life-0000", 10, "sim")
    (step,) = list(steps)
    assert (step.control_source, step.switch_prob, step.episode_step) == ("hold", 0.25, 0)
    assert step.points is not None and step.env_state
    assert [e.kind for e in events if e.kind == "intent"] == ["intent"]


def test_a_refused_reset_takes_no_episode_index(pick_place: Workcell) -> None:
    life, _ = lifecycle(pick_place, None)
    life.begin(reset=False, seed=None, options={}, device=None)
    life.end("aborted", "reset")
    with pytest.raises(SimError):
        life.begin(reset=True, seed=None, options={"object_id": "no_such_object"}, device=None)
    assert life.begin(reset=True, seed=None, options={}, device=None).index == 1


def test_without_a_recording_nothing_is_written_and_nothing_captured(pick_place: Workcell
                                                                     ) -> None:
    life, outlet = lifecycle(pick_place, None)
    life.begin(reset=False, seed=None, options={}, device=None)
    life.capture()
    assert life.scene.captured.points is None and life.scene.captured.env_state is None
    life.record_event(EventKind.INTENT, {})
    assert life.started(HOLD, None).recording is None
    life.end("succeeded", "task_success")
    life.join()
    assert outlet.events(RecordingClosed) == []


def test_a_recording_that_cannot_open_is_reported_and_the_episode_runs(pick_place: Workcell,
                                                                       tmp_path: Path) -> None:
    blocked = tmp_path / "a-file"
    blocked.write_text("not a directory")
    life, outlet = lifecycle(pick_place, blocked)
    episode = life.begin(reset=False, seed=None, options={}, device=None)
    assert life.recording is None and episode.active
    notices = [m for m in outlet.messages if isinstance(m, OperatorNotice)]
    assert [n.code for n in notices] == ["recording_failed"]
