"""``/api/v1/keys``: API keys for admins (create, list, revoke), and ``/api/v1/me`` for anyone.

A created key is in the answer once and nowhere else: the server keeps its digest only. Revoking
keeps the row (its name, role and times stay on record, and the sessions it created still name
it); a revoked key is refused from then on, by every server sharing the database.
"""

from __future__ import annotations

import asyncio
from datetime import datetime
from typing import Annotated

from fastapi import APIRouter, Query, status
from pydantic import AfterValidator, BaseModel, ConfigDict, Field, Strict
from starlette.requests import HTTPConnection

from protocol.vocabulary import Role
from server.api.errors import error_responses
from server.api.params import MAX_NAME_LENGTH, NAME_PATTERN, KeyId, check_name
from server.auth.dependencies import Admin, AnyRole
from server.auth.keyring import KeyRing
from server.auth.middleware import AuthGate
from storage.db import ApiKey
from storage.errors import NotFoundError

router = APIRouter(tags=["keys"])


class KeyCreate(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)

    name: Annotated[str, AfterValidator(check_name)] = Field(
        min_length=1, max_length=MAX_NAME_LENGTH, json_schema_extra={"pattern": NAME_PATTERN},
        description="Who holds the key. An operator key acts as the operator of this name.")
    role: Annotated[Role, Strict(False)] = Field(  # strict refuses a str for an enum
        description="operator | trainer | admin (docs/security.md).")


class KeyOut(BaseModel):
    id: str = Field(json_schema_extra={"format": "uuid"})
    name: str
    role: Role
    created_at: datetime
    last_used_at: datetime | None = Field(description="To the minute.")
    revoked_at: datetime | None


class KeyCreated(KeyOut):
    key: str = Field(description="The key: `Authorization: Bearer <key>`. Shown only once.")


class KeyPage(BaseModel):
    items: list[KeyOut]


class Me(BaseModel):
    key_id: str = Field(json_schema_extra={"format": "uuid"})
    name: str
    role: Role


def keyring(connection: HTTPConnection) -> KeyRing:
    gate: AuthGate = connection.app.state.auth
    return gate.keyring


def _out(row: ApiKey) -> KeyOut:
    return KeyOut(id=str(row.id), name=row.name, role=row.role, created_at=row.created_at,
                  last_used_at=row.last_used_at, revoked_at=row.revoked_at)


@router.post("/keys", status_code=status.HTTP_201_CREATED, response_model=KeyCreated,
             responses=error_responses(400, 422))
async def create_key(admin: Admin, body: KeyCreate, connection: HTTPConnection) -> KeyCreated:
    """Issue a key; the answer holds it, once."""
    issued = await asyncio.to_thread(keyring(connection).issue, body.name, body.role)
    return KeyCreated(**_out(issued.row).model_dump(), key=issued.key)


@router.get("/keys", response_model=KeyPage, responses=error_responses(422))
async def list_keys(
    admin: Admin, connection: HTTPConnection,
    include_revoked: Annotated[bool, Query(description="List revoked keys too.")] = True,
) -> KeyPage:
    """Every key, oldest first (never the keys themselves: the server does not have them)."""
    rows = await asyncio.to_thread(keyring(connection).keys, include_revoked=include_revoked)
    return KeyPage(items=[_out(r) for r in rows])


@router.delete("/keys/{key_id}", response_model=KeyOut,
               responses=error_responses((404, "No key with this id."), 422))
async def revoke_key(admin: Admin, key_id: KeyId, connection: HTTPConnection) -> KeyOut:
    """Revoke a key (again: no change). Its row stays, with the revocation time."""
    try:
        row = await asyncio.to_thread(keyring(connection).revoke, key_id)
    except NotFoundError:
        raise NotFoundError(f"no key {key_id!r}") from None
    return _out(row)


@router.get("/me", response_model=Me)
async def whoami(principal: AnyRole) -> Me:
    """The key this request was made with: its id, holder name and role."""
    return Me(key_id=principal.key_id, name=principal.name, role=principal.role)
