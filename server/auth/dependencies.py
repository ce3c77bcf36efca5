"""What the routes declare: the caller (`Principal`) in one of the roles their policy allows.

`server.auth.middleware` has authenticated the request already (everything under ``/api/``);
these dependencies read the principal it left and check the role, 403 otherwise. Declared as a
route's first parameter, the role check comes before the route's own parameters are validated
and before any resource is looked up, so a role that may not call a route learns nothing from
it (not even whether an id exists). The `HTTPBearer` scheme is what puts the key into
`/openapi.json` (``securitySchemes.ApiKey``, and ``security`` on every operation that needs one).

Which sessions, episodes and calibrations an operator key may see is `Principal.owns`; the
routes apply it (a session or episode of someone else's answers 404, as an unknown id would).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer

from protocol.vocabulary import Role
from server.api.errors import error_responses
from server.auth.middleware import REALM
from server.auth.principal import (
    ADMIN_ROLES,
    DRIVING_ROLES,
    EVERY_ROLE,
    READING_ROLES,
    TRAINING_ROLES,
    Principal,
)

BEARER = HTTPBearer(auto_error=False, scheme_name="ApiKey",
                    description="An API key (`tandem keys create`): `Authorization: Bearer "
                                "tandem_<id>_<secret>`. Roles: docs/security.md.")


def current_principal(
    request: Request,
    _credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(BEARER)],
) -> Principal:
    principal = getattr(request.state, "principal", None)
    if not isinstance(principal, Principal):  # a route outside /api/ that asked for a key
        raise HTTPException(401, "no API key: send 'Authorization: Bearer <key>'",
                            headers={"WWW-Authenticate": REALM})
    return principal


def require(roles: frozenset[Role]) -> Callable[..., Principal]:
    allowed = " or ".join(sorted(roles))

    def check(principal: Annotated[Principal, Depends(current_principal)]) -> Principal:
        if principal.role not in roles:
            raise HTTPException(403, f"this needs an {allowed} key; key {principal.name!r} is "
                                     f"{principal.role}")
        return principal

    return check


AnyRole = Annotated[Principal, Depends(require(EVERY_ROLE))]
"""Any valid key (operator keys then see only their own)."""
Driver = Annotated[Principal, Depends(require(DRIVING_ROLES))]
"""Operators (their own sessions and calibrations) and admins."""
Admin = Annotated[Principal, Depends(require(ADMIN_ROLES))]
Training = Annotated[Principal, Depends(require(TRAINING_ROLES))]
"""Trainers and admins: policy releases and retraining jobs."""
Reader = Annotated[Principal, Depends(require(READING_ROLES))]
"""Trainers and admins: everything across operators, and episode review."""


def auth_responses() -> dict[int | str, dict[str, Any]]:
    """The statuses every route under /api/ may answer for its key."""
    return error_responses(401, 403, 429)
