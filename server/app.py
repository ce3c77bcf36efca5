"""The FastAPI application factory: `create_app(settings)` is THE app (`tandem serve` runs it)."""

from __future__ import annotations

import asyncio
import logging
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from server.api.admin_routes import ADMIN_ROUTERS
from server.api.errors import error_responses, install_error_handlers
from server.api.routes import episodes, health, keys, releases, retraining, sessions
from server.auth.access_log import install_redacting_filter
from server.auth.dependencies import auth_responses
from server.auth.errors import StartupRefused
from server.auth.middleware import ApiKeyMiddleware
from server.auth.secret import server_secret
from server.auth.startup import prepare_auth
from server.cluster.forwarding import ForwardingMiddleware
from server.cluster.identity import public_url, server_id
from server.cluster.lease import ServerLease
from server.policies.resolver import PolicyResolver
from server.retraining.scheduler import RetrainScheduler
from server.sessions.manager import SessionManager
from server.sessions.policy_refresh import follow_promotions
from server.settings import TandemSettings
from server.startup import prepare_storage
from server.web import routes as web_routes
from server.ws import operator
from storage.objectstore import open_object_store

log = logging.getLogger(__name__)
API_PREFIX = "/api/v1"


def _manager_runs(app: FastAPI, session_id: str) -> bool:
    manager = getattr(app.state, "manager", None)
    return manager is not None and manager.find(session_id) is not None


def create_app(settings: TandemSettings | None = None) -> FastAPI:
    settings = settings or TandemSettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        try:
            secret = await asyncio.to_thread(server_secret, settings)  # refused before storage
            journal = await prepare_storage(settings)
            try:
                app.state.auth = await asyncio.to_thread(prepare_auth, settings, journal.db,
                                                         secret)
            except BaseException:
                journal.close()
                raise
        except StartupRefused as exc:
            log.error("refusing to start: %s", exc)
            raise
        app.state.database = journal.db
        assert settings.object_store_url is not None  # filled in by the settings validator
        app.state.policies = PolicyResolver(journal.db,
                                            open_object_store(settings.object_store_url),
                                            settings.data_dir / "policy_cache")
        manager = SessionManager(settings, journal)
        app.state.manager = manager
        watchdog = asyncio.get_running_loop().create_task(manager.watch(), name="watchdog")
        follower = asyncio.get_running_loop().create_task(
            follow_promotions(manager, app.state.policies, settings.retrain.poll_s),
            name="policy-refresh")
        lease = ServerLease(journal.db, journal.server_id or server_id(settings),
                            public_url(settings), settings, on_reaped=manager.end_all)
        app.state.server_id = lease.server_id
        leasing = asyncio.get_running_loop().create_task(lease.run(), name="server-lease")
        scheduler = None
        if settings.retrain.scheduler:  # a thread; each job runs in a process of its own
            scheduler = RetrainScheduler(settings, journal.db)
            scheduler.start()
        try:
            yield
        finally:
            watchdog.cancel()
            follower.cancel()
            if scheduler is not None:
                await asyncio.to_thread(scheduler.stop)
            await manager.shutdown()
            leasing.cancel()
            try:
                await asyncio.to_thread(lease.stop)
            except Exception:  # the database may be what is failing: the lease then runs out
                log.exception("could not end this server's lease")

    app = FastAPI(
        title="Tandem",
        summary="Human-in-the-loop data collection for dexterous manipulation.",
        version="0.1.0",
        lifespan=lifespan,
    )
    app.state.settings = settings
    install_error_handlers(app)
    install_redacting_filter()
    # A control call for a session another server runs goes there (after authentication).
    app.add_middleware(
        ForwardingMiddleware,
        local=lambda session_id: _manager_runs(app, session_id),
        database=lambda: getattr(app.state, "database", None),
        server_id=lambda: getattr(app.state, "server_id", None))
    # Every HTTP request under /api/ is authenticated here first; each route checks its role.
    app.add_middleware(ApiKeyMiddleware)
    app.include_router(health.router)
    app.include_router(sessions.router, prefix=API_PREFIX, responses=auth_responses())
    app.include_router(episodes.router, prefix=API_PREFIX, responses=auth_responses())
    app.include_router(keys.router, prefix=API_PREFIX, responses=auth_responses())
    for router in ADMIN_ROUTERS:
        app.include_router(router, prefix=API_PREFIX, responses=auth_responses())
    app.include_router(releases.router, prefix=API_PREFIX, responses=auth_responses())
    app.include_router(retraining.router, prefix=API_PREFIX, responses=auth_responses())
    app.include_router(operator.router, prefix=API_PREFIX)  # its own per-session token
    # Operator page, robot models, /api/v1/calibrations: their errors are `ErrorBody`s too.
    app.include_router(web_routes.router, responses=error_responses(400, 404, 422))
    return app
