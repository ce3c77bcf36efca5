"""An earlier run's session detail (read from the index) lists its abandoned branches, each
branch naming the episode and step it continues."""

from __future__ import annotations

from pathlib import Path

from server.api.routes.sessions import past_session_detail
from server.sessions.history import SessionHistory
from storage.db import Database, create_episode, create_session, finish_episode, upgrade_database


def test_a_past_sessions_detail_shows_its_branches(tmp_path: Path) -> None:
    url = f"sqlite+pysqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    database = Database.open(url)
    with database.transaction() as tx:
        session = create_session(tx, task="pick_place", robot="xarm7_ability", mode="autonomy")
        first = create_episode(tx, session.id, seed=4)
        finish_episode(tx, first.id, status="rewound", step_count=80, failure_reason="rewind")
        second = create_episode(tx, session.id, seed=4, rewound_from=(first.id, 60))
        finish_episode(tx, second.id, status="succeeded", step_count=30)
        session_id = str(session.id)
    history = SessionHistory(database)
    past = history.find(session_id)
    assert past is not None
    detail = past_session_detail(past, history.episodes(session_id)).model_dump(mode="json")
    database.close()
    assert [(e["index"], e["status"]) for e in detail["episodes"]] == [(0, "rewound"),
                                                                      (1, "succeeded")]
    assert detail["episodes"][0]["rewound_from"] is None
    assert detail["episodes"][1]["rewound_from"] == {
        "episode": 0, "episode_id": f"{session_id}-0000", "step": 60, "sim_time": None}
