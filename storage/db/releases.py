"""Which version of each policy kind new episodes run: promote, refuse, pin, unpin, roll back.

A kind with no ``policy_releases`` row, or one whose ``promoted_version_id`` is NULL, runs its
shipped checkpoint. Every change is one ``policy_release_events`` row, and so is a refusal (the
gate found a regression: the row keeps both sets of figures). A pinned kind keeps its version
until a person unpins it: the gate then records a refusal instead of promoting, and a person's
promote is refused too (pin another version, or unpin first), so a pin cannot be undone by
accident.

Rolling back returns to the version promoted before the current one: the history is replayed
as a stack (a promotion or a pin to another version pushes, a rollback pops), so two rollbacks
go two promotions back rather than flipping between two versions.
"""

from __future__ import annotations

import uuid
from typing import Any

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.models import PolicyVersion
from storage.db.release_models import PolicyRelease, PolicyReleaseEvent
from storage.db.rows import as_uuid, fetch, json_object
from storage.db.types import utc_now
from storage.db.vocabulary import ReleaseAction, validate_identifier
from storage.errors import InvalidStateError, InvalidValueError

_MOVES = (ReleaseAction.PROMOTED, ReleaseAction.PINNED, ReleaseAction.ROLLED_BACK)


def get_release(tx: Transaction, kind: str, *, for_update: bool = False) -> PolicyRelease:
    """The release row of ``kind`` (a fresh, unsaved-until-flushed one: the shipped
    checkpoint, unpinned, when the kind never had one)."""
    validate_identifier(kind, "policy kind")
    row = tx.get(PolicyRelease, kind, with_for_update=for_update)
    if row is None:
        row = PolicyRelease(kind=kind, promoted_version_id=None, pinned=False,
                            updated_at=utc_now())
        tx.add(row)
        tx.flush()
    return row


def promoted_version(tx: Transaction, kind: str) -> PolicyVersion | None:
    """The version new episodes of ``kind`` run; None: the shipped checkpoint. Read-only."""
    validate_identifier(kind, "policy kind")
    row = tx.get(PolicyRelease, kind)
    if row is None or row.promoted_version_id is None:
        return None
    return tx.get(PolicyVersion, row.promoted_version_id)


def list_releases(tx: Transaction) -> list[PolicyRelease]:
    return list(tx.scalars(select(PolicyRelease).order_by(PolicyRelease.kind)))


def promote_version(tx: Transaction, kind: str, version_id: uuid.UUID | str, *,
                    actor: str | None, reason: str | None = None,
                    figures: dict[str, Any] | None = None,
                    job_id: uuid.UUID | str | None = None) -> PolicyReleaseEvent:
    """Make ``version_id`` what new episodes of ``kind`` run. A pinned kind refuses
    (`InvalidStateError`): unpin it, or pin the version."""
    release = get_release(tx, kind, for_update=True)
    version = _version_of(tx, kind, version_id)
    if release.pinned:
        raise InvalidStateError(
            f"{kind} is pinned to {_label(tx, release.promoted_version_id, kind)}; unpin it "
            "(or pin the version you want) before promoting")
    return _move(tx, release, ReleaseAction.PROMOTED, version.id, actor=actor, reason=reason,
                 figures=figures, job_id=job_id)


def record_refusal(tx: Transaction, kind: str, version_id: uuid.UUID | str, *,
                   actor: str | None, reason: str, figures: dict[str, Any] | None = None,
                   job_id: uuid.UUID | str | None = None) -> PolicyReleaseEvent:
    """The gate did not promote ``version_id`` (a regression, or a pinned kind): recorded
    with its figures; what episodes run is unchanged."""
    release = get_release(tx, kind, for_update=True)
    version = _version_of(tx, kind, version_id)
    return _event(tx, kind, ReleaseAction.REFUSED, version.id, release.promoted_version_id,
                  actor=actor, reason=reason, figures=figures, job_id=job_id)


def pin_version(tx: Transaction, kind: str, version_id: uuid.UUID | str | None = None, *,
                actor: str | None, reason: str | None = None) -> PolicyReleaseEvent:
    """Pin ``kind`` to ``version_id`` (None: the version promoted now)."""
    release = get_release(tx, kind, for_update=True)
    target = (release.promoted_version_id if version_id is None
              else _version_of(tx, kind, version_id).id)
    release.pinned = True
    return _move(tx, release, ReleaseAction.PINNED, target, actor=actor, reason=reason)


def unpin(tx: Transaction, kind: str, *, actor: str | None,
          reason: str | None = None) -> PolicyReleaseEvent:
    """Let the gate promote ``kind`` again; the promoted version stays. Unpinning an unpinned
    kind is refused (`InvalidStateError`): it would record a change that did not happen."""
    release = get_release(tx, kind, for_update=True)
    if not release.pinned:
        raise InvalidStateError(f"{kind} is not pinned")
    release.pinned = False
    release.updated_at = utc_now()
    current = release.promoted_version_id
    return _event(tx, kind, ReleaseAction.UNPINNED, current, current, actor=actor,
                  reason=reason)


def rollback(tx: Transaction, kind: str, to_version_id: uuid.UUID | str | None = None, *,
             actor: str | None, reason: str | None = None) -> PolicyReleaseEvent:
    """Return ``kind`` to the version promoted before the current one (or to
    ``to_version_id``); a pin stays, on the version rolled back to. With no earlier promotion
    there is nothing to roll back to (`InvalidStateError`); rolling back the first promotion
    returns to the shipped checkpoint."""
    release = get_release(tx, kind, for_update=True)
    if to_version_id is not None:
        target: uuid.UUID | None = _version_of(tx, kind, to_version_id).id
    else:
        stack = _promotion_stack(tx, kind)
        if len(stack) < 2:
            raise InvalidStateError(f"{kind} has no earlier promoted version to roll back to")
        target = stack[-2]
    if target == release.promoted_version_id:
        raise InvalidStateError(f"{kind} already runs {_label(tx, target, kind)}")
    return _move(tx, release, ReleaseAction.ROLLED_BACK, target, actor=actor, reason=reason)


def list_release_events(tx: Transaction, *, kind: str | None = None,
                        limit: int | None = 100) -> list[PolicyReleaseEvent]:
    """The history, newest first."""
    query = select(PolicyReleaseEvent).order_by(PolicyReleaseEvent.created_at.desc(),
                                                PolicyReleaseEvent.id.desc())
    if kind is not None:
        query = query.where(PolicyReleaseEvent.kind == kind)
    if limit is not None:
        query = query.limit(limit)
    return list(tx.scalars(query))


# ---------------------------------------------------------------------------- internals


def _version_of(tx: Transaction, kind: str, version_id: uuid.UUID | str) -> PolicyVersion:
    version = fetch(tx, PolicyVersion, as_uuid(version_id, "policy version id"))
    if version.kind != kind:
        raise InvalidValueError(f"{version.label} is not a {kind} policy")
    return version


def _label(tx: Transaction, version_id: uuid.UUID | None, kind: str) -> str:
    if version_id is None:
        return f"{kind}@shipped"
    row = tx.get(PolicyVersion, version_id)
    return row.label if row is not None else str(version_id)


def _promotion_stack(tx: Transaction, kind: str) -> list[uuid.UUID | None]:
    """The promoted versions, oldest at the bottom, as the history left them (None: the
    shipped checkpoint, always at the bottom)."""
    events = tx.scalars(select(PolicyReleaseEvent)
                        .where(PolicyReleaseEvent.kind == kind,
                               PolicyReleaseEvent.action.in_(_MOVES))
                        .order_by(PolicyReleaseEvent.created_at, PolicyReleaseEvent.id))
    stack: list[uuid.UUID | None] = [None]
    for event in events:
        if event.action == ReleaseAction.ROLLED_BACK and len(stack) > 1:
            stack.pop()
        if stack[-1] != event.version_id:
            stack.append(event.version_id)
    return stack


def _move(tx: Transaction, release: PolicyRelease, action: ReleaseAction,
          target: uuid.UUID | None, *, actor: str | None, reason: str | None,
          figures: dict[str, Any] | None = None,
          job_id: uuid.UUID | str | None = None) -> PolicyReleaseEvent:
    previous = release.promoted_version_id
    release.promoted_version_id = target
    release.updated_at = utc_now()
    return _event(tx, release.kind, action, target, previous, actor=actor, reason=reason,
                  figures=figures, job_id=job_id)


def _event(tx: Transaction, kind: str, action: ReleaseAction, version_id: uuid.UUID | None,
           previous: uuid.UUID | None, *, actor: str | None, reason: str | None,
           figures: dict[str, Any] | None = None,
           job_id: uuid.UUID | str | None = None) -> PolicyReleaseEvent:
    row = PolicyReleaseEvent(kind=kind, action=action, version_id=version_id,
                             previous_version_id=previous, actor=actor, reason=reason,
                             figures=json_object(figures, "figures"),
                             job_id=None if job_id is None else as_uuid(job_id, "job id"),
                             created_at=utc_now())
    tx.add(row)
    tx.flush()
    return row
