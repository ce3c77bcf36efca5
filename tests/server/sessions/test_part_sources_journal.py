"""The database journal writes the part sources of the typed worker events into the control
segments (a boundary at a part's change, none at a change that moves nobody's command), and
its control events name them where they differ from the overall source."""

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
    PartSources,
)
from storage.db import Database, list_control_segments, list_events, upgrade_database

H, P, HOLD = ControlSource.HUMAN, ControlSource.POLICY_HAND, ControlSource.HOLD


def _change(step: int, source: ControlSource, trigger: str, signal: Signal,
            parts: PartSources, previous: ControlSource) -> ControlChanged:
    return ControlChanged(
        episode=0, step=step, source=source, trigger=trigger, previous=previous, signal=signal,
        sim_time=step / 20, state=ControlState.HUMAN, previous_state=ControlState.HOLD,
        policies=None, hand_over=None, wall_time=0.0, parts=parts)


def test_the_journal_indexes_the_part_sources(tmp_path: Path) -> None:
    url = f"sqlite+pysqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    journal = DatabaseJournal(Database.open(url), None, tmp_path / "recordings")
    settings = TandemSettings(data_dir=tmp_path, record=False)

    async def scenario() -> LiveSession:
        request = SessionCreate(task="pick_place")
        session = LiveSession(await journal.register(request), request, settings, journal)
        deliver = session._on_worker_message
        deliver(EpisodeStarted(
            episode=0, episode_id="s-0000", seed=1, reset_options={}, task="pick_place",
            robot="xarm7_ability", target_object="box_00", recording=None,
            control=ControlStamp(HOLD, "failure:no_input", 0.0, PartSources(HOLD, P)),
            policies=None, wall_time=0.0))
        deliver(_change(2, H, "manual", Signal.INPUT_FRESH, PartSources(H, H), HOLD))
        deliver(_change(8, H, "manual", Signal.HAND_RELEASED, PartSources(H, P), H))
        deliver(_change(12, H, "manual", Signal.PAUSED, PartSources(H, P), H))  # nobody moves
        deliver(_change(15, HOLD, "failure:stale_input", Signal.INPUT_STALE,
                        PartSources(HOLD, P), H))
        deliver(EpisodeEnded(episode=0, step=20, outcome="succeeded", reason="task_success",
                             steps=20, sim_time=1.0, duration_s=1.0, success=True,
                             wall_time=0.0))
        return session

    session = asyncio.run(scenario())
    journal.close()
    database = Database.open(url)
    with database.read() as tx:
        events = list_events(tx, session_id=session.id)
        episode_id = next(e.episode_id for e in events if e.kind == "episode_start")
        segments = [(s.source, s.arm_source, s.hand_source, s.start_step, s.end_step)
                    for s in list_control_segments(tx, episode_id)]
        controls = [e.payload for e in events if e.kind == "control"]
        start = next(e.payload for e in events if e.kind == "episode_start")
    database.close()
    assert segments == [(HOLD, HOLD, P, 0, 2), (H, H, H, 2, 8), (H, H, P, 8, 15),
                        (HOLD, HOLD, P, 15, 20)]
    assert start["control"]["hand_source"] == "policy:hand"
    # The episode's start opens the first segment with a control event of its own.
    assert [(c.get("arm_source"), c.get("hand_source")) for c in controls] == [
        ("hold", "policy:hand"), (None, None), ("human", "policy:hand"),
        ("human", "policy:hand"), ("hold", "policy:hand")]
    assert [c["segment"] for c in controls] == [0, 1, 2, 2, 3]
