"""Operators and their input devices, with the calibration that persists per device."""

from __future__ import annotations

import uuid

from sqlalchemy import select

from storage.db.database import Transaction
from storage.db.models import Device, Operator
from storage.db.rows import as_uuid, fetch, insert
from storage.db.vocabulary import validate_identifier, validate_name
from storage.errors import NotFoundError


def create_operator(tx: Transaction, name: str, *, display_name: str | None = None) -> Operator:
    """A new operator; :class:`ConflictError` if the name is taken."""
    row = Operator(name=validate_name(name, "operator name"), display_name=display_name)
    return insert(tx, row, f"an operator named {name!r} already exists")


def get_operator(tx: Transaction, operator_id: uuid.UUID | str) -> Operator:
    return fetch(tx, Operator, operator_id)


def get_operator_by_name(tx: Transaction, name: str) -> Operator:
    row = tx.scalars(select(Operator).where(Operator.name == name)).one_or_none()
    if row is None:
        raise NotFoundError(f"no operator named {name!r}")
    return row


def ensure_operator(tx: Transaction, name: str, *, display_name: str | None = None) -> Operator:
    """The operator with this name, created if new (what a login or session start needs)."""
    try:
        return get_operator_by_name(tx, name)
    except NotFoundError:
        return create_operator(tx, name, display_name=display_name)


def list_operators(tx: Transaction) -> list[Operator]:
    return list(tx.scalars(select(Operator).order_by(Operator.name)))


def register_device(
    tx: Transaction, *, kind: str, name: str, operator_id: uuid.UUID | str | None = None
) -> Device:
    """The device ``(operator, kind, name)``, created if new; its calibration is kept."""
    validate_identifier(kind, "device kind")
    validate_name(name, "device name")
    owner = None if operator_id is None else as_uuid(operator_id, "operator_id")
    if owner is not None:
        fetch(tx, Operator, owner)
    query = select(Device).where(Device.kind == kind, Device.name == name)
    query = query.where(
        Device.operator_id.is_(None) if owner is None else Device.operator_id == owner
    )
    existing = tx.scalars(query).one_or_none()
    if existing is not None:
        return existing
    return insert(
        tx, Device(kind=kind, name=name, operator_id=owner), f"device {kind}/{name} already exists"
    )


def get_device(tx: Transaction, device_id: uuid.UUID | str) -> Device:
    return fetch(tx, Device, device_id)


def list_devices(tx: Transaction, *, operator_id: uuid.UUID | str | None = None) -> list[Device]:
    query = select(Device).order_by(Device.kind, Device.name, Device.id)
    if operator_id is not None:
        query = query.where(Device.operator_id == as_uuid(operator_id, "operator_id"))
    return list(tx.scalars(query))
