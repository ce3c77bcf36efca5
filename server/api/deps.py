"""Typed dependency aliases the routes declare (``manager: ManagerDep``)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends
from starlette.requests import HTTPConnection

from server.api.params import SessionId
from server.policies.resolver import PolicyResolver
from server.sessions.manager import SessionManager
from server.sessions.session import LiveSession
from server.settings import TandemSettings
from storage.db import Database


def get_settings(connection: HTTPConnection) -> TandemSettings:
    return connection.app.state.settings


def get_manager(connection: HTTPConnection) -> SessionManager:
    return connection.app.state.manager


def get_database(connection: HTTPConnection) -> Database:
    return connection.app.state.database


def get_policy_resolver(connection: HTTPConnection) -> PolicyResolver:
    return connection.app.state.policies


SettingsDep = Annotated[TandemSettings, Depends(get_settings)]
ManagerDep = Annotated[SessionManager, Depends(get_manager)]
DatabaseDep = Annotated[Database, Depends(get_database)]
PoliciesDep = Annotated[PolicyResolver, Depends(get_policy_resolver)]


def get_session(session_id: SessionId, manager: ManagerDep) -> LiveSession:
    return manager.get(session_id)  # SessionNotFound -> 404 (see server.api.errors)


SessionDep = Annotated[LiveSession, Depends(get_session)]
