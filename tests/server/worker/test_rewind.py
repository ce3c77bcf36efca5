"""Rewind in the worker, in-process with the real simulator and real recordings: the episode
ends ``rewound``, a linked branch starts from the recorded state of the step it went back to,
and a moment the worker does not hold is refused with the range it does."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from protocol import Rewind
from protocol.vocabulary import EpisodeOutcome, EventKind
from server.worker.events import EpisodeEnded, EpisodeStarted
from server.worker.mailbox import MailboxBatch
from server.worker.messages import Command, CommandResult, OperatorIntent, OperatorNotice
from server.worker.runtime import SessionRuntime
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from storage.recording.reader import iter_steps, read_events, read_meta
from tests.server.worker.session_io import Collector, Operator
from tests.server.worker.test_runtime import make_runtime


@pytest.fixture(scope="module")
def workcell() -> Any:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


@pytest.fixture(scope="module")
def mapper(workcell: Workcell) -> TeleopMapper:
    return TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)


def drive(runtime: SessionRuntime, operator: Operator, steps: int) -> None:
    for i in range(steps):  # the clutched controller rises: every step moves the arm
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.003 * i, 0.0])))


def rewind(runtime: SessionRuntime, seconds: float, episode: int | None = None,
           request_id: int = 7) -> CommandResult:
    outlet = runtime.outlet
    assert isinstance(outlet, Collector)
    runtime.tick(MailboxBatch(None, commands=[Command("rewind", request_id, seconds=seconds,
                                                      episode=episode)]))
    return next(m for m in reversed(outlet.messages)
                if isinstance(m, CommandResult) and m.request_id == request_id)


def same_state(a: dict[str, np.ndarray], b: dict[str, np.ndarray], atol: float) -> bool:
    return a.keys() == b.keys() and all(np.allclose(a[k], b[k], rtol=0, atol=atol) for k in a)


def steps(runtime: SessionRuntime) -> int:
    episode = runtime.lifecycle.episode
    assert episode is not None
    return episode.steps


def test_rewind_ends_the_branch_and_restores_the_recorded_state(workcell, mapper,
                                                               tmp_path: Path) -> None:
    runtime, outlet = make_runtime(workcell, mapper, tmp_path)
    operator = Operator()
    drive(runtime, operator, 30)
    assert steps(runtime) == 31  # the start's tick took a step too
    assert rewind(runtime, 0.5).ok  # 10 steps at 20 Hz: back to the state step 21 acted on
    drive(runtime, operator, 5)  # the rewind's tick took the branch's first step (a hold)
    runtime.end_session("session_end")
    runtime.join_recordings()

    ended = outlet.events(EpisodeEnded)
    assert [(e.episode, e.outcome, e.reason, e.steps) for e in ended] == [
        (0, EpisodeOutcome.REWOUND, "rewind", 31), (1, EpisodeOutcome.ABORTED, "session_end", 6)]
    started = outlet.events(EpisodeStarted)[-1]
    assert started.episode == 1 and started.seed == 3 and started.rewound_from is not None
    assert started.rewound_from.payload() == {"episode": 0, "episode_id": "test-0000",
                                              "step": 21, "sim_time": 1.05}
    assert started.payload()["rewound_from"]["step"] == 21

    abandoned, branch = tmp_path / "test-0000.mcap", tmp_path / "test-0001.mcap"
    old_steps, new_steps = list(iter_steps(abandoned)), list(iter_steps(branch))
    assert len(old_steps) == 31 and len(new_steps) == 6  # the abandoned branch is kept whole
    old, new = old_steps[21].env_state, new_steps[0].env_state
    assert old is not None and new is not None
    # The branch starts from the recorded state: PhysX's articulation reads back what was set
    # to within a float32 rounding (measured: at most 4e-9 in a joint, exact elsewhere).
    assert same_state(old, new, atol=1e-7)
    assert not same_state(old_steps[30].env_state or {}, new, atol=1e-4)
    # The branch's steps count from 0; its sim time goes on from the moment it went back to.
    assert [s.episode_step for s in new_steps] == list(range(6))
    assert new_steps[0].sim_time == pytest.approx(old_steps[21].sim_time)
    # The hold after the rewind keeps the targets in force then, not the measured joints.
    np.testing.assert_allclose(new_steps[0].action, old_steps[20].action)
    assert new_steps[0].control_source == "hold" and new_steps[1].control_source == "human"

    assert read_meta(branch).extra["rewound_from"] == started.rewound_from.payload()
    (event,) = read_events(abandoned, kind=EventKind.REWIND)
    assert event.episode_step == 31
    assert event.payload == {"step": 21, "seconds": 0.5, "to_episode": 1,
                             "to_episode_id": "test-0001"}


def test_a_moment_not_held_is_refused_with_the_valid_range(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None, rewind_buffer_s=1.0)
    operator = Operator()
    drive(runtime, operator, 9)
    assert steps(runtime) == 10
    before = rewind(runtime, 0.6, request_id=2)  # 12 steps back: before the episode's start
    assert not before.ok and before.invalid == "seconds"
    assert "valid range is 0.05 to 0.5 s back (steps 0 to 9 of episode 0" in str(before.error)
    drive(runtime, operator, 39)
    assert steps(runtime) == 50
    beyond = rewind(runtime, 1.5, request_id=3)  # within the episode, beyond the 1 s buffer
    assert not beyond.ok and "valid range is 0.05 to 1 s back (steps 30 to 49" in str(
        beyond.error)
    tiny = rewind(runtime, 0.01, request_id=4)  # rounds to no step at all
    assert not tiny.ok and "valid range" in str(tiny.error)
    other = rewind(runtime, 0.5, episode=3, request_id=5)
    assert not other.ok and "episode 3 is not the current episode (0)" in str(other.error)
    assert other.invalid == "episode"
    assert outlet.events(EpisodeEnded) == []  # nothing refused ended anything
    at = steps(runtime)
    assert rewind(runtime, 1.0, episode=0, request_id=6).ok
    assert outlet.events(EpisodeStarted)[-1].rewound_from.step == at - 20  # type: ignore[union-attr]


def test_the_operator_socket_rewind_is_answered_in_order(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    drive(runtime, operator, 7)
    too_far = OperatorIntent(Rewind(seq=100, t=0.0, seconds=2.0), 0.0)
    fine = OperatorIntent(Rewind(seq=101, t=0.0, seconds=0.2), 0.0)
    runtime.tick(MailboxBatch(None, intents=[too_far, fine]))
    (notice,) = [m for m in outlet.messages if isinstance(m, OperatorNotice)]
    assert notice.code == "rewind_refused" and notice.ref_seq == 100
    assert "valid range is 0.05 to 0.4 s back" in notice.message
    assert outlet.events(EpisodeStarted)[-1].rewound_from.step == 4  # type: ignore[union-attr]
    # Right after a reset nothing of the new episode is held yet.
    runtime.tick(MailboxBatch(None, intents=[operator.intent("reset"),
                                             OperatorIntent(Rewind(seq=102, t=0.0,
                                                                   seconds=0.2), 0.0)]))
    notice = [m for m in outlet.messages if isinstance(m, OperatorNotice)][-1]
    assert notice.ref_seq == 102 and "nothing to rewind to yet" in notice.message


def test_a_failure_that_ended_the_episode_can_be_rewound(workcell, mapper) -> None:
    runtime, outlet = make_runtime(workcell, mapper, None)
    operator = Operator()
    drive(runtime, operator, 11)
    runtime.tick(MailboxBatch(None, intents=[operator.intent("mark_failure")]))
    assert steps(runtime) == 12
    assert rewind(runtime, 0.25).ok  # the episode ended: its last states are still there
    ended = outlet.events(EpisodeEnded)
    assert [(e.episode, e.outcome) for e in ended] == [(0, EpisodeOutcome.FAILED)]
    started = outlet.events(EpisodeStarted)[-1]
    assert started.episode == 1 and started.rewound_from is not None
    assert started.rewound_from.step == 7

