"""The routers of the admins' and the dashboard's REST (review, downloads, statistics,
listings, live sessions), for the app factory to include under ``/api/v1``."""

from __future__ import annotations

from fastapi import APIRouter

from server.api.routes import downloads, listings, live, review, stats

ADMIN_ROUTERS: tuple[APIRouter, ...] = (review.router, downloads.router, stats.router,
                                        listings.router, live.router)
