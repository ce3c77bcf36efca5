"""The database journal links each control segment a policy drives to the registered version
that drove it (the index's answer to "which version did this correction correct"), and leaves
the link empty where a person or hold drives, or the policy is a shipped checkpoint."""

from __future__ import annotations

import asyncio
from pathlib import Path

from protocol import ControlSource, EpisodeOutcome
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
    PolicyVersions,
)
from storage.db import (
    Database,
    list_control_segments,
    list_events,
    register_policy_version,
    upgrade_database,
)

TASK, HUMAN = ControlSource.POLICY_TASK, ControlSource.HUMAN_CORRECTION


def _episode(index: int, label: str) -> list[object]:
    policies = PolicyVersions(label, None)

    def change(step: int, source: ControlSource, previous: ControlSource, trigger: str,
               state: ControlState) -> ControlChanged:
        return ControlChanged(
            episode=index, step=step, source=source, trigger=trigger, previous=previous,
            signal=Signal.INPUT_FRESH, sim_time=step / 20, state=state,
            previous_state=ControlState.HOLD, policies=policies, hand_over=None,
            wall_time=0.0, parts=PartSources.whole(source))

    return [
        EpisodeStarted(episode=index, episode_id=f"s-{index:04d}", seed=index, reset_options={},
                       task="pick_place", robot="xarm7_ability", target_object="box_00",
                       recording=None, control=ControlStamp(TASK, "manual", 0.0,
                                                            PartSources.whole(TASK)),
                       policies=policies, wall_time=0.0),
        change(10, HUMAN, TASK, "failure:no_progress", ControlState.HUMAN_CORRECTION),
        change(20, TASK, HUMAN, "manual", ControlState.POLICY_TASK),
        EpisodeEnded(episode=index, step=30, outcome=EpisodeOutcome.SUCCEEDED,
                     reason="task_success", steps=30, sim_time=1.5, duration_s=1.5,
                     success=True, wall_time=0.0)]


def test_policy_segments_name_the_registered_version_that_drove_them(tmp_path: Path) -> None:
    url = f"sqlite+pysqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    database = Database.open(url)
    with database.transaction() as tx:
        version = register_policy_version(tx, kind="task_pick_place",
                                          checkpoint_key="ckpt/t1.pt").id
    database.close()
    journal = DatabaseJournal(Database.open(url), None, tmp_path / "recordings")
    settings = TandemSettings(data_dir=tmp_path, record=False)

    async def scenario() -> LiveSession:
        request = SessionCreate(task="pick_place", mode="autonomy")
        session = LiveSession(await journal.register(request), request, settings, journal)
        for index, label in enumerate(("task_pick_place@1", "task_pick_place@shipped+ba866b48")):
            for event in _episode(index, label):
                session._on_worker_message(event)  # type: ignore[arg-type]
        return session

    session = asyncio.run(scenario())
    journal.close()
    database = Database.open(url)
    with database.read() as tx:
        starts = [e.episode_id for e in list_events(tx, session_id=session.id)
                  if e.kind == "episode_start" and e.episode_id is not None]
        segments = [[(s.source, s.start_step, s.policy_version_id)
                     for s in list_control_segments(tx, episode)] for episode in starts]
    database.close()
    assert segments[0] == [(TASK, 0, version), (HUMAN, 10, None), (TASK, 20, version)]
    # A shipped checkpoint has no row to point at: the segments say who, the events which file.
    assert segments[1] == [(TASK, 0, None), (HUMAN, 10, None), (TASK, 20, None)]
