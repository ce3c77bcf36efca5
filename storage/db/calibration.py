"""Operator <-> robot calibration, kept per operator and device so nobody recalibrates at start.

A `Calibration` says how one operator's device maps onto the robot, on top of the server's fixed
per-frame alignment (`welcome.alignment`): a rotation applied to the device's tracking frame (for
an operator who does not face the robot the way the frame convention assumes), a motion scale,
and free-form per-device offsets (a controller's grip-to-wrist offset, a SpaceMouse's rest bias,
hand size...). Bridges apply it on the operator side before they send, so the server and the
recordings always see the input the operator's motion meant (Bunny-VisionPro
re-averages 200 frames at every start; GELLO loses offsets on a power cycle).

Keyed by (operator, device kind, device model): the same Quest used by two people is two
calibrations; one person's Quest and SpaceMouse are two more.
"""

from __future__ import annotations

import math
import uuid
from dataclasses import dataclass
from datetime import datetime
from typing import Any

from sqlalchemy import Float, ForeignKey, String, UniqueConstraint, select
from sqlalchemy.orm import Mapped, mapped_column

from storage.db.base import Base
from storage.db.database import Transaction
from storage.db.ids import new_id
from storage.db.operators import ensure_operator, get_operator_by_name
from storage.db.rows import insert, json_object
from storage.db.types import utc_now
from storage.db.vocabulary import validate_identifier, validate_name
from storage.errors import InvalidValueError, NotFoundError

IDENTITY_ROTATION: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
ORTHONORMAL_TOLERANCE = 1e-4
SCALE_RANGE = (1e-3, 1e3)


class Calibration(Base):
    """One operator's calibration of one device (kind + model)."""

    __tablename__ = "calibrations"
    __table_args__ = (UniqueConstraint("operator_id", "device_kind", "device_model"),)

    id: Mapped[uuid.UUID] = mapped_column(primary_key=True, default=new_id)
    operator_id: Mapped[uuid.UUID] = mapped_column(
        ForeignKey("operators.id", ondelete="CASCADE"), index=True
    )
    device_kind: Mapped[str] = mapped_column(String(64))
    device_model: Mapped[str] = mapped_column(String(128))
    rotation: Mapped[dict[str, Any]]
    """``{"matrix": [9 floats]}``: row-major 3x3, tracking frame -> calibrated tracking frame."""
    scale: Mapped[float] = mapped_column(Float)
    offsets: Mapped[dict[str, Any]]
    created_at: Mapped[datetime] = mapped_column(default=utc_now)
    updated_at: Mapped[datetime] = mapped_column(default=utc_now, onupdate=utc_now)


@dataclass(frozen=True)
class CalibrationRecord:
    """A calibration as callers use it (a plain value, detached from any session)."""

    operator: str
    device_kind: str
    device_model: str
    rotation: tuple[float, ...]
    scale: float
    offsets: dict[str, Any]
    updated_at: datetime


def validate_rotation(rotation: Any) -> tuple[float, ...]:
    """Nine finite floats forming a proper rotation (orthonormal, determinant +1), row-major."""
    try:
        values = tuple(float(v) for v in rotation)
    except (TypeError, ValueError):
        raise InvalidValueError("rotation must be 9 numbers (row-major 3x3)") from None
    if len(values) != 9 or not all(math.isfinite(v) for v in values):
        raise InvalidValueError(f"rotation must be 9 finite numbers, got {len(values)}")
    rows = [values[0:3], values[3:6], values[6:9]]
    for i in range(3):
        for j in range(3):
            dot = sum(rows[i][k] * rows[j][k] for k in range(3))
            if abs(dot - (1.0 if i == j else 0.0)) > ORTHONORMAL_TOLERANCE:
                raise InvalidValueError("rotation is not orthonormal")
    (a, b, c), (d, e, f), (g, h, k) = rows
    determinant = a * (e * k - f * h) - b * (d * k - f * g) + c * (d * h - e * g)
    if determinant < 0:
        raise InvalidValueError("rotation is a reflection (determinant -1)")
    return values


def validate_scale(scale: Any) -> float:
    low, high = SCALE_RANGE
    if isinstance(scale, bool) or not isinstance(scale, int | float) or not math.isfinite(scale) \
            or not low <= scale <= high:
        raise InvalidValueError(f"scale must be a number in [{low:g}, {high:g}], got {scale!r}")
    return float(scale)


def _record(row: Calibration, operator: str) -> CalibrationRecord:
    return CalibrationRecord(
        operator=operator, device_kind=row.device_kind, device_model=row.device_model,
        rotation=tuple(float(v) for v in row.rotation["matrix"]), scale=float(row.scale),
        offsets=dict(row.offsets), updated_at=row.updated_at,
    )


def _row(tx: Transaction, operator_id: uuid.UUID, device_kind: str, device_model: str,
         *, for_update: bool = False) -> Calibration | None:
    query = select(Calibration).where(
        Calibration.operator_id == operator_id, Calibration.device_kind == device_kind,
        Calibration.device_model == device_model)
    if for_update:
        query = query.with_for_update()
    return tx.scalars(query).one_or_none()


def get_calibration(
    tx: Transaction, *, operator: str, device_kind: str, device_model: str = ""
) -> CalibrationRecord:
    """The saved calibration of this operator's device; :class:`NotFoundError` if none."""
    validate_identifier(device_kind, "device kind")
    owner = get_operator_by_name(tx, validate_name(operator, "operator name"))
    row = _row(tx, owner.id, device_kind, device_model)
    if row is None:
        raise NotFoundError(
            f"no calibration for operator {operator!r}, device {device_kind}/{device_model!r}")
    return _record(row, owner.name)


def save_calibration(
    tx: Transaction,
    *,
    operator: str,
    device_kind: str,
    device_model: str = "",
    rotation: Any = IDENTITY_ROTATION,
    scale: Any = 1.0,
    offsets: dict[str, Any] | None = None,
) -> CalibrationRecord:
    """Create or replace the calibration of this operator's device (the operator is created if
    new, as a first login would). Returns what was stored."""
    validate_identifier(device_kind, "device kind")
    if not isinstance(device_model, str) or len(device_model) > 128:
        raise InvalidValueError("device model must be a string of at most 128 characters")
    matrix = validate_rotation(rotation)
    factor = validate_scale(scale)
    extra = json_object(offsets, "offsets")
    owner = ensure_operator(tx, validate_name(operator, "operator name"))
    row = _row(tx, owner.id, device_kind, device_model, for_update=True)
    if row is None:
        row = insert(tx, Calibration(operator_id=owner.id, device_kind=device_kind,
                                     device_model=device_model, rotation={"matrix": list(matrix)},
                                     scale=factor, offsets=extra),
                     f"calibration {operator}/{device_kind}/{device_model} was just created")
    row.rotation = {"matrix": list(matrix)}
    row.scale = factor
    row.offsets = extra
    row.updated_at = utc_now()
    tx.flush()
    return _record(row, owner.name)
