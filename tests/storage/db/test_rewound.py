"""Rewound branches in the index (SQLite and PostgreSQL): an episode names the branch it
continues, and every selection leaves abandoned branches out unless it asks for them."""

from __future__ import annotations

import pytest

from storage.db import Database, EpisodeFilter, finish_episode, list_episodes
from storage.errors import InvalidFilterError, InvalidValueError
from tests.storage.db.helpers import at, new_episode, new_session


def _ids(db: Database, **criteria: object) -> list[str]:
    with db.read() as tx:
        return [str(e.id) for e in list_episodes(tx, EpisodeFilter.from_mapping(
            {"sort": "started_at", **criteria}))]


def _chain(db: Database) -> list[str]:
    """Episode 0 rewound at step 30 into 1 (succeeded); 2 failed and was rewound into 3
    (succeeded); 4 an ordinary success."""
    with db.transaction() as tx:
        session = new_session(tx)
        ids = []
        plan = [("rewound", None), ("succeeded", (0, 30)), ("failed", None),
                ("succeeded", (2, 55)), ("succeeded", None)]
        for index, (status, link) in enumerate(plan):
            rewound_from = (ids[link[0]], link[1]) if link is not None else None
            episode = new_episode(tx, session, started_at=at(index), rewound_from=rewound_from)
            finish_episode(tx, episode.id, status=status, step_count=60, ended_at=at(50))
            ids.append(str(episode.id))
        rows = {str(e.id): e for e in list_episodes(tx, EpisodeFilter(rewound="include"))}
        assert str(rows[ids[1]].rewound_from_episode_id) == ids[0]
        assert rows[ids[1]].rewound_from_step == 30
        assert rows[ids[0]].rewound_from_episode_id is None
        return ids


def test_abandoned_branches_are_left_out_by_default(database: Database) -> None:
    first, second, third, fourth, fifth = _chain(database)
    assert _ids(database) == [second, fourth, fifth]  # what training, exports and freezes get
    assert _ids(database, status="succeeded") == [second, fourth, fifth]
    assert _ids(database, status="failed") == []  # the failed one was rewound: abandoned
    assert _ids(database, rewound="include") == [first, second, third, fourth, fifth]
    assert _ids(database, rewound="only") == [first, third]
    assert _ids(database, status="rewound") == [first]  # asked for by name


def test_a_bad_link_or_flag_is_refused(database: Database) -> None:
    with database.transaction() as tx:
        one, other = new_session(tx), new_session(tx)
        elsewhere = new_episode(tx, other)
        with pytest.raises(InvalidValueError, match="another session"):
            new_episode(tx, one, rewound_from=(elsewhere.id, 3))
        with pytest.raises(InvalidValueError, match="rewound_from step"):
            new_episode(tx, other, rewound_from=(elsewhere.id, -1))
    with pytest.raises(InvalidFilterError, match="rewound"):
        EpisodeFilter.from_mapping({"rewound": "sometimes"})
