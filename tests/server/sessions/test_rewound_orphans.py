"""After a crash the next server indexes recordings its predecessor never indexed; a rewound
branch's recording keeps its link (``extra.rewound_from``) to the episode it continues."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from server.sessions.reconcile import reconcile_session
from server.worker.mailbox import MailboxBatch
from server.worker.messages import Command
from server.worker.teleop import TeleopMapper
from sim.workcell import Workcell
from storage.db import Database, EpisodeFilter, create_session, list_episodes, upgrade_database
from tests.server.worker.session_io import Operator
from tests.server.worker.test_runtime import make_runtime


@pytest.fixture(scope="module")
def workcell() -> Any:
    cell = Workcell("pick_place")
    yield cell
    cell.close()


def test_an_orphan_branch_is_indexed_with_its_link(workcell: Workcell, tmp_path: Path) -> None:
    url = f"sqlite+pysqlite:///{tmp_path / 'tandem.db'}"
    upgrade_database(url)
    database = Database.open(url)
    with database.transaction() as tx:
        session_id = str(create_session(tx, task="pick_place", robot="xarm7_ability",
                                        mode="teleop").id)
    recordings = tmp_path / "recordings"
    # The worker records two episodes (the second a rewind's branch); no row was ever written.
    mapper = TeleopMapper(workcell.spec, 1.0 / workcell.control_hz)
    runtime, _ = make_runtime(workcell, mapper, recordings / session_id, session_id=session_id)
    operator = Operator()
    for i in range(20):
        runtime.tick(MailboxBatch(operator.controller([0.0, 0.003 * i, 0.0])))
    runtime.tick(MailboxBatch(None, commands=[Command("rewind", 9, seconds=0.25)]))
    runtime.end_session("session_end")
    runtime.join_recordings()

    with database.transaction() as tx:
        reconcile_session(tx, session_id, recordings, adopt_orphans=True)
    with database.read() as tx:
        rows = list_episodes(tx, EpisodeFilter(rewound="include", sort="started_at"))
        found = [(r.index_in_session, r.status, r.rewound_from_step) for r in rows]
        links = [r.rewound_from_episode_id for r in rows]
        ids = [r.id for r in rows]
    database.close()
    assert found == [(0, "rewound", None), (1, "aborted", 21 - 5)]
    assert links == [None, ids[0]]
