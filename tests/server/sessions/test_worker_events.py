"""The server's side of the typed worker events: a session tracks its episodes from their fields,
and the database journal turns them into the index's rows (SQLite), as the pipe delivers them."""

from __future__ import annotations

import asyncio
from pathlib import Path

from protocol import ControlSource
from server.api.schemas import SessionCreate
from server.arbiter import ControlState, Signal
from server.sessions.db_journal import DatabaseJournal
from server.sessions.session import LiveSession
from server.settings import TandemSettings
from server.worker.events import (
    ControlChanged,
    ControlStamp,
    EpisodeEnded,
    EpisodeStarted,
    RecordingClosed,
)
from storage.db import Database, list_control_segments, list_events, upgrade_database


def started(index: int) -> EpisodeStarted:
    return EpisodeStarted(
        episode=index, episode_id=f"s-{index:04d}", seed=40 + index,
        reset_options={"object_split": "held_out"}, task="pick_place", robot="xarm7_ability",
        target_object="box_00", recording=None,
        control=ControlStamp(ControlSource.HOLD, "failure:no_input", 0.0), policies=None,
        wall_time=0.0)


def control(step: int, source: ControlSource, trigger: str, signal: Signal,
            state: ControlState, previous: ControlSource, previous_state: ControlState
            ) -> ControlChanged:
    return ControlChanged(
        episode=0, step=step, source=source, trigger=trigger, previous=previous, signal=signal,
        sim_time=step / 20, state=state, previous_state=previous_state, policies=None,
        hand_over=None, wall_time=0.0)


def test_episodes_segments_and_events_follow_the_typed_events(tmp_path: Path) -> None:
    url = f"sqlite+pysqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    journal = DatabaseJournal(Database.open(url), None, tmp_path / "recordings")
    settings = TandemSettings(data_dir=tmp_path, record=False)

    async def scenario() -> LiveSession:
        request = SessionCreate(task="pick_place")
        session = LiveSession(await journal.register(request), request, settings, journal)
        deliver = session._on_worker_message  # what the pipe reader calls
        deliver(started(0))
        session.operator_connected(1, resumed=False)
        deliver(control(3, ControlSource.HUMAN, "manual", Signal.INPUT_FRESH,
                        ControlState.HUMAN, ControlSource.HOLD, ControlState.HOLD))
        deliver(EpisodeEnded(episode=0, step=9, outcome="succeeded", reason="task_success",
                             steps=9, sim_time=0.45, duration_s=1.0, success=True,
                             wall_time=0.0))
        # The hold between episodes is announced to the operator but is no segment.
        deliver(control(9, ControlSource.HOLD, "episode_end", Signal.EPISODE_OVER,
                        ControlState.HOLD, ControlSource.HUMAN, ControlState.HUMAN))
        deliver(RecordingClosed(episode=0, totals=None, error="OSError: disk full",
                                wall_time=0.0))
        return session

    session = asyncio.run(scenario())
    journal.close()
    (episode,) = session.episodes
    assert (episode.index, episode.seed, episode.reset_options) == (
        0, 40, {"object_split": "held_out"})
    assert (episode.status, episode.reason, episode.steps, episode.sim_time) == (
        "succeeded", "task_success", 9, 0.45)

    database = Database.open(url)
    with database.transaction() as tx:
        events = list_events(tx, session_id=session.id)
        episode_id = next(e.episode_id for e in events if e.kind == "episode_start")
        segments = [(s.source, s.trigger, s.start_step, s.start_sim_time)
                    for s in list_control_segments(tx, episode_id)]
        kinds = [e.kind for e in events if e.kind not in ("control", "control_change")]
        payloads = {e.kind: e.payload for e in events}
    database.close()
    assert segments == [("hold", "failure:no_input", 0, 0.0), ("human", "manual", 3, 0.15)]
    assert kinds == ["episode_start", "operator_connected", "episode_end", "recording_closed"]
    assert payloads["operator_connected"] == {"connection": 1, "resumed": False}
    assert payloads["episode_end"]["outcome"] == "succeeded"
    assert payloads["recording_closed"] == {"error": "OSError: disk full"}
