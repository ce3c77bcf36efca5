"""This server's lease in the shared database, and reaping the servers whose lease ran out.

Every `TandemSettings.lease_renew_s` the server renews its lease (valid `lease_s`) and looks for
servers whose lease expired: their live sessions and running episodes become ``interrupted``
(reason `SERVER_LOST`), so what a dead server left is visibly over within ``lease_s +
lease_renew_s`` rather than "running" until it returns. When it does return, its start-up
rebuilds those episodes from the recordings on its own disk (`server.startup`).

A server that finds it was given up for dead (a stall, or the database out of reach, longer than
its lease) logs it and ends its live sessions (`on_reaped`): the index already says they are
interrupted, so going on would collect steps that no index row counts. Their recordings are
closed and reconciled as after any end.

The first renewal runs as soon as the lease task starts, and the lease was taken at the end of
start-up's storage preparation: on a loaded host the rest of start-up (keys, policies) must not
eat into the lease before the first renewal. Renewals run on a thread of their own, not the
event loop's shared pool: a burst of blocking request work (key checks, listings) queued there
must not delay a renewal past the lease on a loaded host.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor

from server.settings import TandemSettings
from storage.db import Database, reap_expired_servers, register_server, renew_lease, stop_server
from storage.errors import StorageError

log = logging.getLogger(__name__)
SERVER_LOST = "server_lost"
"""The end reason of the sessions and episodes of a server whose lease ran out."""


class ServerLease:
    def __init__(self, database: Database, server_id: str, public_url: str,
                 settings: TandemSettings,
                 on_reaped: Callable[[], Awaitable[None]] | None = None) -> None:
        self.database = database
        self.on_reaped = on_reaped
        self.server_id = server_id
        self.public_url = public_url
        self.lease_s = settings.lease_s
        self.renew_s = settings.lease_renew_s
        self.reaped_servers = 0
        self._thread = ThreadPoolExecutor(max_workers=1, thread_name_prefix="lease")

    def register(self) -> None:
        with self.database.transaction() as tx:
            register_server(tx, self.server_id, public_url=self.public_url, lease_s=self.lease_s)

    def tick(self) -> bool:
        """Renew, then reap (blocking: run it off the event loop). True: this server had been
        given up for dead."""
        with self.database.transaction() as tx:
            renewal = renew_lease(tx, self.server_id, lease_s=self.lease_s)
            if not renewal.renewed:
                register_server(tx, self.server_id, public_url=self.public_url,
                                lease_s=self.lease_s)
            elif renewal.was_reaped:
                log.error("server %s: another server took this one for dead (lease of %.0f s "
                          "expired) and marked its live sessions interrupted; ending them",
                          self.server_id, self.lease_s)
        with self.database.transaction() as tx:
            for reaped in reap_expired_servers(tx, reason=SERVER_LOST):
                self.reaped_servers += 1
                log.warning("server %s stopped renewing its lease: marked its %d live sessions "
                            "and %d running episodes interrupted", reaped.server_id,
                            reaped.sessions, reaped.episodes)
        return renewal.was_reaped

    async def run(self) -> None:
        while True:
            try:
                was_reaped = await asyncio.get_running_loop().run_in_executor(self._thread,
                                                                              self.tick)
            except (StorageError, OSError) as exc:
                log.warning("server %s: lease renewal failed: %s", self.server_id, exc)
            except Exception:  # the database driver's own errors: keep trying
                log.exception("server %s: lease renewal failed", self.server_id)
            else:
                if was_reaped and self.on_reaped is not None:
                    await self.on_reaped()
            await asyncio.sleep(self.renew_s)

    def stop(self) -> None:
        """A clean shutdown: the lease ends now (the server ended its own sessions)."""
        self._thread.shutdown(wait=True, cancel_futures=True)  # no renewal after the end
        with self.database.transaction() as tx:
            stop_server(tx, self.server_id)
