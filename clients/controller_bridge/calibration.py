"""Operator-side calibration: applied to every device pose before it is sent, stored on the server.

The server maps device motion to robot motion with a fixed alignment per frame convention
(``welcome.alignment``: ``delta_base = scale * R @ delta_tracking``). That alignment assumes the
operator faces the robot the way the convention says; a real operator stands wherever the room
allows and prefers a motion scale of their own. `PoseCalibration` is that personal layer:

    p_sent = scale * R_cal @ p_device
    q_sent = q(R_cal) * q_device * q(offset)         (orientation: world-side R_cal, local offset)

The server's clutch uses relative motion only, so scaling absolute positions scales every motion
delta by exactly ``scale``, and ``R_cal`` re-aims them. ``offsets`` holds per-device values that
the device mappings read (a SpaceMouse's rest bias, a gamepad's dead zone, a controller's
grip-to-wrist offset pose ``pose_offset = {"p": [...], "q": [...]}``).

Saved per (operator, device kind, device model) through ``/api/v1/calibrations`` and loaded at
the next start, so nobody re-averages frames at every start or loses offsets on a power cycle.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, Self

import httpx
import numpy as np

from clients.controller_bridge.errors import CalibrationError
from clients.session.credentials import auth_headers
from clients.session.urls import API_PREFIX, http_base
from protocol.rotations import (
    InvalidRotation,
    as_quaternion,
    axis_angle_to_matrix,
    check_rotation,
    matrix_to_quaternion,
    quaternion_multiply,
    quaternion_to_matrix,
)

Frame = Literal["y_up", "z_up"]
UP_AXIS: dict[str, np.ndarray] = {"y_up": np.array([0.0, 1.0, 0.0]),
                                  "z_up": np.array([0.0, 0.0, 1.0])}
FORWARD_AXIS: dict[str, np.ndarray] = {"y_up": np.array([0.0, 0.0, -1.0]),
                                       "z_up": np.array([1.0, 0.0, 0.0])}
MIN_FORWARD_MOTION_M = 0.05
"""A forward-alignment stroke shorter than this (horizontally) is too noisy to aim by."""


@dataclass(frozen=True)
class PoseCalibration:
    """Rotation (3x3), motion scale and per-device offsets; identity by default."""

    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    scale: float = 1.0
    offsets: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        try:
            object.__setattr__(self, "rotation", check_rotation(self.rotation))
        except InvalidRotation as exc:
            raise CalibrationError(f"calibration rotation: {exc}") from None
        if not (isinstance(self.scale, int | float) and math.isfinite(self.scale)
                and 1e-3 <= self.scale <= 1e3):
            raise CalibrationError(f"scale must be in [0.001, 1000], got {self.scale!r}")
        if not isinstance(self.offsets, dict):
            raise CalibrationError("offsets must be a JSON object")

    @property
    def is_identity(self) -> bool:
        return bool(np.allclose(self.rotation, np.eye(3)) and self.scale == 1.0
                    and "pose_offset" not in self.offsets)

    def apply(
        self, position: np.ndarray | Sequence[float], quaternion: np.ndarray | Sequence[float]
    ) -> tuple[list[float], list[float]]:
        """The calibrated (position, wxyz quaternion) of a device pose in its tracking frame."""
        p = np.asarray(position, dtype=np.float64)
        q = as_quaternion(np.asarray(quaternion, dtype=np.float64))
        offset = self.offsets.get("pose_offset")
        if offset is not None:
            local_p, local_q = _offset_pose(offset)
            p = p + quaternion_to_matrix(q) @ local_p
            q = quaternion_multiply(q, local_q)
        p_out = self.scale * (self.rotation @ p)
        q_out = quaternion_multiply(matrix_to_quaternion(self.rotation), q)
        return [float(v) for v in p_out], [float(v) for v in as_quaternion(q_out)]

    def to_json(self) -> dict[str, Any]:
        return {"rotation": [float(v) for v in self.rotation.reshape(-1)],
                "scale": float(self.scale), "offsets": dict(self.offsets)}

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Self:
        try:
            return cls(rotation=np.asarray(data["rotation"], dtype=np.float64).reshape(3, 3),
                       scale=float(data["scale"]), offsets=dict(data.get("offsets") or {}))
        except (KeyError, TypeError, ValueError) as exc:
            raise CalibrationError(f"unreadable calibration {data!r}: {exc}") from None

    def with_changes(self, **changes: Any) -> PoseCalibration:
        values: dict[str, Any] = {
            "rotation": self.rotation, "scale": self.scale, "offsets": dict(self.offsets),
        }
        values.update(changes)
        return PoseCalibration(**values)


def _offset_pose(offset: Any) -> tuple[np.ndarray, np.ndarray]:
    try:
        p = np.asarray(offset.get("p", [0.0, 0.0, 0.0]), dtype=np.float64).reshape(3)
        q = as_quaternion(offset.get("q", [1.0, 0.0, 0.0, 0.0]))
    except (AttributeError, TypeError, ValueError, InvalidRotation):
        raise CalibrationError(f"pose_offset must be {{'p': [3], 'q': [4]}}, got {offset!r}"
                               ) from None
    return p, q


def forward_alignment(start: np.ndarray | Sequence[float], end: np.ndarray | Sequence[float],
                      frame: Frame = "y_up") -> np.ndarray:
    """The rotation about the frame's up axis that turns the operator's "forward" into the
    frame's forward (what the server's alignment assumes points at the robot).

    The operator moves the device from `start` to `end` in the direction they consider towards
    the robot; only the horizontal part of that stroke counts.
    """
    up, forward = UP_AXIS[frame], FORWARD_AXIS[frame]
    stroke = np.asarray(end, dtype=np.float64) - np.asarray(start, dtype=np.float64)
    horizontal = stroke - (stroke @ up) * up
    length = float(np.linalg.norm(horizontal))
    if not math.isfinite(length) or length < MIN_FORWARD_MOTION_M:
        raise CalibrationError(
            f"move the device at least {MIN_FORWARD_MOTION_M * 100:.0f} cm towards the robot "
            f"(horizontal stroke was {length * 100:.1f} cm)")
    direction = horizontal / length
    angle = math.atan2(float(np.cross(direction, forward) @ up), float(direction @ forward))
    return axis_angle_to_matrix(up, angle)


@dataclass(frozen=True)
class DeviceKey:
    """What a calibration is stored under."""

    operator: str
    device_kind: str
    device_model: str = ""


class CalibrationStore:
    """``/api/v1/calibrations`` on the server at ``base_url`` (async); ``api_key`` as
    `clients.session.credentials` resolves it (default: ``TANDEM_API_KEY``)."""

    def __init__(self, base_url: str, *, timeout_s: float = 10.0, api_key: str | None = None
                 ) -> None:
        self._http = httpx.AsyncClient(base_url=http_base(base_url) + API_PREFIX,
                                       timeout=timeout_s, trust_env=False,
                                       headers=auth_headers(api_key))

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(self, *exc_info: object) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        await self._http.aclose()

    async def load(self, key: DeviceKey) -> PoseCalibration | None:
        """The saved calibration, or ``None`` when this operator never calibrated this device."""
        params = {"operator": key.operator, "device_kind": key.device_kind,
                  "device_model": key.device_model}
        response = await self._request("GET", "/calibrations", params=params)
        if response.status_code == 404:
            return None
        return PoseCalibration.from_json(self._json(response))

    async def save(self, key: DeviceKey, calibration: PoseCalibration) -> PoseCalibration:
        body = {"operator": key.operator, "device_kind": key.device_kind,
                "device_model": key.device_model, **calibration.to_json()}
        response = await self._request("PUT", "/calibrations", json=body)
        return PoseCalibration.from_json(self._json(response))

    async def _request(self, method: str, path: str, **kwargs: Any) -> httpx.Response:
        try:
            return await self._http.request(method, path, **kwargs)
        except httpx.HTTPError as exc:
            raise CalibrationError(f"{method} {path}: {type(exc).__name__}: {exc}") from None

    @staticmethod
    def _json(response: httpx.Response) -> dict[str, Any]:
        if not response.is_success:
            raise CalibrationError(
                f"calibration request failed: HTTP {response.status_code}: {response.text[:300]}")
        try:
            data = response.json()
        except ValueError:
            raise CalibrationError("calibration answer is not JSON") from None
        if not isinstance(data, dict):
            raise CalibrationError("calibration answer is not a JSON object")
        return data
