"""Promote, pin, unpin and roll back policy versions: what `tandem policies` and
``/api/v1/policies`` both call (blocking: run it off the event loop).

A version is named by its id, by ``kind@N`` or by ``N``; ``shipped`` names the shipped
checkpoint (a rollback target only: a pin pins a registered version). What comes back is a
plain dict the CLI prints and the REST schemas validate.
"""

from __future__ import annotations

import uuid
from typing import Any

from storage.db import Database, PolicyRelease, PolicyReleaseEvent, Transaction
from storage.db.models import PolicyVersion
from storage.db.policies import find_policy_version, get_policy_version
from storage.db.releases import (
    list_release_events,
    pin_version,
    promote_version,
    rollback,
    unpin,
)
from storage.db.vocabulary import validate_identifier
from storage.errors import InvalidValueError, NotFoundError

ACTIONS = ("promote", "pin", "unpin", "rollback")


def find_version(tx: Transaction, kind: str, ref: str) -> PolicyVersion:
    """The version of `kind` that `ref` names (id, ``kind@N`` or ``N``)."""
    text = ref.strip()
    if "@" in text:
        named, _, number = text.partition("@")
        if named != kind:  # names no version of this kind
            raise NotFoundError(f"{text} is not a {kind} version")
        text = number
    if text.isdigit():
        return find_policy_version(tx, kind, int(text))
    try:
        version_id = uuid.UUID(text)
    except ValueError:
        raise InvalidValueError(
            f"a version is its id, {kind}@N or N; got {ref!r}") from None
    row = get_policy_version(tx, version_id)
    if row.kind != kind:
        raise NotFoundError(f"{row.label} is not a {kind} version")
    return row


def _label(tx: Transaction, kind: str, version_id: uuid.UUID | None) -> str:
    if version_id is None:
        return f"{kind}@shipped"
    row = tx.get(PolicyVersion, version_id)
    return row.label if row is not None else str(version_id)


def release_view(tx: Transaction, kind: str) -> dict[str, Any]:
    """What new episodes of `kind` run, and whether it is pinned."""
    release = tx.get(PolicyRelease, validate_identifier(kind, "policy kind"))
    promoted = None if release is None else release.promoted_version_id
    return {"kind": kind, "promoted": _label(tx, kind, promoted),
            "promoted_version_id": None if promoted is None else str(promoted),
            "pinned": bool(release is not None and release.pinned),
            "updated_at": None if release is None else release.updated_at.isoformat()}


def event_view(tx: Transaction, event: PolicyReleaseEvent) -> dict[str, Any]:
    return {"id": str(event.id), "kind": event.kind, "action": str(event.action),
            "version": _label(tx, event.kind, event.version_id),
            "previous": _label(tx, event.kind, event.previous_version_id),
            "actor": event.actor, "reason": event.reason, "figures": event.figures,
            "job_id": None if event.job_id is None else str(event.job_id),
            "created_at": event.created_at.isoformat()}


def change_release(database: Database, action: str, kind: str, version: str | None, *,
                   actor: str, reason: str | None = None) -> dict[str, Any]:
    """Do `action` (promote | pin | unpin | rollback) on `kind`; the release as it is after,
    with the event that recorded it. Storage errors (unknown version, pinned, nothing to roll
    back to) propagate: the API maps them to 404/409/422."""
    validate_identifier(kind, "policy kind")
    if action not in ACTIONS:
        raise InvalidValueError(f"action must be one of {', '.join(ACTIONS)}; got {action!r}")
    with database.transaction() as tx:
        target = None
        if version is not None and version.strip() != "shipped":
            target = find_version(tx, kind, version).id
        if action == "promote":
            if target is None:
                raise InvalidValueError("promote names a registered version (id, kind@N, N)")
            event = promote_version(tx, kind, target, actor=actor, reason=reason)
        elif action == "pin":
            event = pin_version(tx, kind, target, actor=actor, reason=reason)
        elif action == "unpin":
            event = unpin(tx, kind, actor=actor, reason=reason)
        else:
            event = rollback(tx, kind, target, actor=actor, reason=reason)
        return {**release_view(tx, kind), "event": event_view(tx, event)}


def release_history(database: Database, kind: str | None = None,
                    limit: int = 100) -> list[dict[str, Any]]:
    with database.read() as tx:
        return [event_view(tx, e) for e in list_release_events(tx, kind=kind, limit=limit)]
