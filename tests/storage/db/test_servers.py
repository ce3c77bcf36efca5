"""Server leases and reaping a dead server's sessions (`storage.db.servers`)."""

from __future__ import annotations

from storage.db import (
    Database,
    EpisodeStatus,
    SessionStatus,
    create_episode,
    get_server,
    get_session,
    lease_alive,
    reap_expired_servers,
    register_server,
    renew_lease,
    stop_server,
)
from storage.db.models import EpisodeRow
from tests.storage.db.helpers import at, new_session

LEASE_S = 15.0


def _live_session_on(tx, server_id: str | None):  # type: ignore[no-untyped-def]
    session = new_session(tx)
    session.server_id = server_id
    session.status = SessionStatus.RUNNING
    episode = create_episode(tx, session.id)
    tx.flush()
    return session.id, episode.id


def test_a_lease_is_alive_until_it_expires_and_renewing_extends_it(database: Database) -> None:
    with database.transaction() as tx:
        row = register_server(tx, "a", public_url="http://a", lease_s=LEASE_S, at=at(0))
        assert lease_alive(row, at(14)) and not lease_alive(row, at(16))
        assert renew_lease(tx, "a", lease_s=LEASE_S, at=at(10)).renewed
        assert lease_alive(get_server(tx, "a"), at(24))  # type: ignore[arg-type]
        assert not renew_lease(tx, "nobody", lease_s=LEASE_S).renewed
        stop_server(tx, "a", at=at(11))
        assert not lease_alive(get_server(tx, "a"), at(12))  # type: ignore[arg-type]


def test_an_expired_server_is_reaped_once_and_only_its_sessions(database: Database) -> None:
    with database.transaction() as tx:
        register_server(tx, "dead", public_url=None, lease_s=LEASE_S, at=at(0))
        register_server(tx, "alive", public_url=None, lease_s=LEASE_S, at=at(0))
        register_server(tx, "stopped", public_url=None, lease_s=LEASE_S, at=at(0))
        renew_lease(tx, "alive", lease_s=LEASE_S, at=at(20))
        stop_server(tx, "stopped", at=at(1))
        dead_session, dead_episode = _live_session_on(tx, "dead")
        alive_session, alive_episode = _live_session_on(tx, "alive")
        unowned_session, _ = _live_session_on(tx, None)
    with database.transaction() as tx:
        reaped = reap_expired_servers(tx, reason="server_lost", at=at(30))
        assert [(r.server_id, r.sessions, r.episodes) for r in reaped] == [("dead", 1, 1)]
        assert reap_expired_servers(tx, reason="server_lost", at=at(31)) == []  # once
    with database.read() as tx:
        dead = get_session(tx, dead_session)
        assert dead.status == SessionStatus.INTERRUPTED and dead.end_reason == "server_lost"
        assert tx.get(EpisodeRow, dead_episode).status == EpisodeStatus.INTERRUPTED  # type: ignore[union-attr]
        assert get_session(tx, alive_session).status == SessionStatus.RUNNING
        assert tx.get(EpisodeRow, alive_episode).status == EpisodeStatus.RUNNING  # type: ignore[union-attr]
        assert get_session(tx, unowned_session).status == SessionStatus.RUNNING


def test_a_server_that_was_given_up_for_dead_learns_it_when_it_renews(database: Database
                                                                      ) -> None:
    with database.transaction() as tx:
        register_server(tx, "slow", public_url=None, lease_s=LEASE_S, at=at(0))
        reap_expired_servers(tx, reason="server_lost", at=at(20))
        renewal = renew_lease(tx, "slow", lease_s=LEASE_S, at=at(21))
        assert renewal.renewed and renewal.was_reaped
        assert not renew_lease(tx, "slow", lease_s=LEASE_S, at=at(22)).was_reaped
