"""The one codec: JSON text frames and an optional compact binary encoding.

Binary frames start with a 3-byte header ``b"T" | version:u8 | kind:u8``. The high-rate messages
(controller, hand, state) have fixed little-endian layouts with float32 vectors (sub-micrometre
resolution at arm's length); every other message travels as kind 0 with a UTF-8 JSON body, so the
binary encoding never lags the JSON one in what it can express.

``decode`` raises only :class:`protocol.errors.ProtocolError` subclasses, whatever the input, and
validates in pydantic's strict mode: a field of the wrong JSON type is ``invalid`` (never
coerced), in both encodings (kind 0 carries JSON; the fixed layouts can only carry their types).
"""

from __future__ import annotations

import json
import math
import re
import struct
from typing import Any, Literal

from pydantic import BaseModel, ValidationError

from protocol.errors import (
    DecodeError,
    MessageTooLarge,
    ProtocolError,
    UnknownMessageType,
    ValidationFailed,
)
from protocol.hand import NUM_HAND_KEYPOINTS
from protocol.limits import MAX_BINARY_STRING_BYTES, Limits
from protocol.messages import (
    ANY_MESSAGE,
    CLIENT_MESSAGE_TYPES,
    MESSAGE_TYPES,
    SERVER_MESSAGE_TYPES,
    ControllerInput,
    HandInput,
    State,
)
from protocol.version import PROTOCOL_VERSION
from protocol.vocabulary import ControlSource, HandPhase

Direction = Literal["client", "server"]

_MAGIC = 0x54  # "T"
_KIND_JSON, _KIND_CONTROLLER, _KIND_HAND, _KIND_STATE = 0, 1, 2, 3
_HEADER = struct.Struct("<BBB")
_SOURCES = list(ControlSource)
_PHASES = list(HandPhase)
_NONE = float("nan")  # binary-only sentinel for an absent optional float; JSON never carries NaN

_CONTROLLER = struct.Struct("<Qd7fff")
_HAND = struct.Struct(f"<Qd7f{3 * NUM_HAND_KEYPOINTS}fffB")
_STATE_HEAD = struct.Struct("<Qdqid")
_STATE_TAIL = struct.Struct("<fBIffqd")
# Only when `State.hand` is set (copilot): after the tail, so every other state keeps its bytes.
_STATE_HAND = struct.Struct("<BBf")
# A JSON escape of a UTF-16 surrogate (\ud800-\udfff): a pair decodes to one character, a lone one
# to a str that is not valid Unicode (it could not even be written to a UTF-8 log).
_SURROGATE_ESCAPE = re.compile(r"\\u[dD][89a-fA-F]")


# --------------------------------------------------------------------------- encoding


def encode_json(message: BaseModel) -> str:
    return message.model_dump_json()


def encode(message: BaseModel, *, binary: bool = False) -> str | bytes:
    return encode_binary(message) if binary else encode_json(message)


def encode_binary(message: BaseModel) -> bytes:
    try:
        return _encode_binary(message)
    except (struct.error, OverflowError) as exc:
        # e.g. a finite float64 beyond float32 range: refuse rather than send inf.
        raise ValidationFailed(f"cannot encode {type(message).__name__} in binary: {exc}") from None


def _encode_binary(message: BaseModel) -> bytes:
    if isinstance(message, ControllerInput):
        return _header(_KIND_CONTROLLER) + _CONTROLLER.pack(
            message.seq, message.t, *message.pose.p, *message.pose.q, message.trigger, message.grip
        ) + _pack_strings(message.buttons)
    if isinstance(message, HandInput):
        flat = [c for point in message.keypoints for c in point]
        return _header(_KIND_HAND) + _HAND.pack(
            message.seq, message.t, *message.wrist.p, *message.wrist.q, *flat,
            message.confidence, _opt(message.pinch), 1 if message.handedness == "right" else 0,
        )
    if isinstance(message, State):
        return _encode_state(message)
    return _header(_KIND_JSON) + encode_json(message).encode()


def _encode_state(m: State) -> bytes:
    parts = [
        _header(_KIND_STATE),
        _STATE_HEAD.pack(m.seq, m.t, m.step, -1 if m.episode is None else m.episode, m.sim_time),
        struct.pack(f"<H{len(m.qpos)}f", len(m.qpos), *m.qpos),
        struct.pack("<7f", *m.ee_pose.p, *m.ee_pose.q),
        struct.pack("<H", len(m.objects)),
    ]
    for name, pose in m.objects.items():
        parts.append(_pack_str(name) + struct.pack("<7f", *pose.p, *pose.q))
    parts.append(struct.pack("<B", _SOURCES.index(m.control.source)) + _pack_str(m.control.trigger))
    parts.append(_STATE_TAIL.pack(
        _opt(m.switch_prob), int(m.clutch), m.timing.loop_overruns, _opt(m.timing.input_age_ms),
        _opt(m.timing.latency_ms), -1 if m.echo_seq is None else m.echo_seq, _opt(m.echo_t),
    ))
    if m.hand is not None:
        parts.append(_STATE_HAND.pack(_SOURCES.index(m.hand.source), _PHASES.index(m.hand.phase),
                                      m.hand.grip_force))
    return b"".join(parts)


def _header(kind: int) -> bytes:
    return _HEADER.pack(_MAGIC, PROTOCOL_VERSION, kind)


def _opt(value: float | None) -> float:
    return _NONE if value is None else value


def _pack_str(text: str) -> bytes:
    raw = text.encode()
    if len(raw) > MAX_BINARY_STRING_BYTES:
        raise ValidationFailed(f"string too long for binary encoding: {len(raw)} bytes")
    return struct.pack("<B", len(raw)) + raw


def _pack_strings(items: list[str]) -> bytes:
    return struct.pack("<B", len(items)) + b"".join(_pack_str(s) for s in items)


# --------------------------------------------------------------------------- decoding


def decode(
    data: str | bytes | bytearray | memoryview,
    *,
    expect: Direction | None = None,
    max_bytes: int = Limits.max_message_bytes,
) -> Any:
    """Parse and validate one frame. ``expect`` restricts to client- or server-sent types."""
    try:
        size = len(data.encode()) if isinstance(data, str) else len(data)
        if size > max_bytes:
            raise MessageTooLarge(f"message of {size} bytes exceeds the {max_bytes}-byte limit")
        if isinstance(data, str):
            obj = _parse_json(data)
        else:
            obj = _parse_binary(bytes(data))
        _check_type(obj, expect)
        # Strict: a wrong type is invalid, not coerced ("5" is no int, true no float).
        return ANY_MESSAGE.validate_python(obj, strict=True)
    except ProtocolError:
        raise
    except ValidationError as exc:
        raise ValidationFailed(_summarise(exc)) from None
    except (RecursionError, MemoryError, OverflowError, ValueError, TypeError) as exc:
        raise DecodeError(f"unreadable message: {type(exc).__name__}") from None


def _reject_constant(name: str) -> float:
    raise DecodeError(f"non-finite number {name} is not allowed")


def _parse_json(text: str) -> dict[str, Any]:
    try:
        obj = json.loads(text, parse_constant=_reject_constant)
    except json.JSONDecodeError as exc:
        raise DecodeError(f"invalid JSON: {exc.msg} at position {exc.pos}") from None
    if not isinstance(obj, dict):
        raise DecodeError("a message must be a JSON object")
    if _SURROGATE_ESCAPE.search(text) is not None:
        _check_unicode(obj)
    return obj


def _check_unicode(value: Any) -> None:
    """Every string (keys too) must be valid Unicode: no lone surrogate from a ``\\u`` escape."""
    if isinstance(value, str):
        try:
            value.encode()
        except UnicodeEncodeError:
            raise DecodeError("a string is not valid Unicode (a lone surrogate escape)") from None
    elif isinstance(value, dict):
        for key, item in value.items():
            _check_unicode(key)
            _check_unicode(item)
    elif isinstance(value, list):
        for item in value:
            _check_unicode(item)


def _check_type(obj: dict[str, Any], expect: Direction | None) -> None:
    kind = obj.get("type")
    if not isinstance(kind, str):
        raise DecodeError("message has no string 'type' field")
    if kind not in MESSAGE_TYPES:
        raise UnknownMessageType(f"unknown message type {kind[:40]!r}")
    allowed = {"client": CLIENT_MESSAGE_TYPES, "server": SERVER_MESSAGE_TYPES,
               None: MESSAGE_TYPES}[expect]
    if kind not in allowed:
        raise UnknownMessageType(f"{kind!r} is not a {expect}-sent message")


class _Reader:
    def __init__(self, raw: bytes, offset: int) -> None:
        self.raw, self.offset = raw, offset

    def take(self, fmt: struct.Struct | str) -> tuple[Any, ...]:
        layout = fmt if isinstance(fmt, struct.Struct) else struct.Struct(fmt)
        try:
            values = layout.unpack_from(self.raw, self.offset)
        except struct.error:
            raise DecodeError("binary frame is truncated") from None
        self.offset += layout.size
        return values

    def string(self) -> str:
        (length,) = self.take("<B")
        chunk = self.raw[self.offset:self.offset + length]
        if len(chunk) != length:
            raise DecodeError("binary frame is truncated")
        self.offset += length
        try:
            return chunk.decode()
        except UnicodeDecodeError:
            raise DecodeError("binary string is not UTF-8") from None

    @property
    def remaining(self) -> int:
        """Bytes not read yet."""
        return len(self.raw) - self.offset

    def finish(self) -> None:
        if self.offset != len(self.raw):
            raise DecodeError(f"{len(self.raw) - self.offset} trailing bytes in binary frame")


def _none_if_nan(value: float) -> float | None:
    return None if math.isnan(value) else value


def _flag(value: int, name: str) -> bool:
    """A u8 that must be 0 or 1: anything else is not a frame this version writes."""
    if value not in (0, 1):
        raise DecodeError(f"binary {name} byte is {value}, expected 0 or 1")
    return bool(value)


def _pose(values: tuple[float, ...]) -> dict[str, list[float]]:
    return {"p": list(values[:3]), "q": list(values[3:7])}


def _parse_binary(raw: bytes) -> dict[str, Any]:
    reader = _Reader(raw, 0)
    magic, version, kind = reader.take(_HEADER)
    if magic != _MAGIC:
        raise DecodeError("binary frame does not start with the Tandem magic byte")
    if version != PROTOCOL_VERSION:
        raise DecodeError(
            f"binary frame is protocol version {version}, expected {PROTOCOL_VERSION}")
    if kind == _KIND_JSON:
        try:
            return _parse_json(raw[_HEADER.size:].decode())
        except UnicodeDecodeError:
            raise DecodeError("JSON body is not UTF-8") from None
    if kind == _KIND_CONTROLLER:
        seq, t, *pose, trigger, grip = reader.take(_CONTROLLER)
        (count,) = reader.take("<B")
        buttons = [reader.string() for _ in range(count)]
        reader.finish()
        return {"type": "controller", "seq": seq, "t": t, "pose": _pose(tuple(pose)),
                "trigger": trigger, "grip": grip, "buttons": buttons}
    if kind == _KIND_HAND:
        values = reader.take(_HAND)
        reader.finish()
        seq, t, wrist = values[0], values[1], values[2:9]
        flat = values[9:9 + 3 * NUM_HAND_KEYPOINTS]
        confidence, pinch, right = values[-3], values[-2], values[-1]
        return {"type": "hand", "seq": seq, "t": t, "wrist": _pose(wrist),
                "keypoints": [list(flat[i:i + 3]) for i in range(0, len(flat), 3)],
                "confidence": confidence, "pinch": _none_if_nan(pinch),
                "handedness": "right" if _flag(right, "handedness") else "left"}
    if kind == _KIND_STATE:
        return _parse_state(reader)
    raise UnknownMessageType(f"unknown binary message kind {kind}")


def _parse_state(reader: _Reader) -> dict[str, Any]:
    seq, t, step, episode, sim_time = reader.take(_STATE_HEAD)
    (n,) = reader.take("<H")
    qpos = list(reader.take(f"<{n}f"))
    ee = reader.take("<7f")
    (k,) = reader.take("<H")
    objects = {}
    for _ in range(k):
        name = reader.string()
        objects[name] = _pose(reader.take("<7f"))
    (source_index,) = reader.take("<B")
    if source_index >= len(_SOURCES):
        raise DecodeError(f"unknown control source index {source_index}")
    trigger = reader.string()
    switch_prob, clutch, overruns, age, latency, echo_seq, echo_t = reader.take(_STATE_TAIL)
    hand = _parse_state_hand(reader) if reader.remaining else None
    reader.finish()
    return {
        "type": "state", "seq": seq, "t": t, "step": step,
        "episode": None if episode < 0 else episode, "sim_time": sim_time, "qpos": qpos,
        "ee_pose": _pose(ee), "objects": objects,
        "control": {"source": _SOURCES[source_index].value, "trigger": trigger},
        "switch_prob": _none_if_nan(switch_prob), "clutch": _flag(clutch, "clutch"),
        "timing": {"loop_overruns": overruns, "input_age_ms": _none_if_nan(age),
                   "latency_ms": _none_if_nan(latency)},
        "echo_seq": None if echo_seq < 0 else echo_seq, "echo_t": _none_if_nan(echo_t),
        **({"hand": hand} if hand is not None else {}),
    }


def _parse_state_hand(reader: _Reader) -> dict[str, Any]:
    source_index, phase_index, grip_force = reader.take(_STATE_HAND)
    if source_index >= len(_SOURCES):
        raise DecodeError(f"unknown hand source index {source_index}")
    if phase_index >= len(_PHASES):
        raise DecodeError(f"unknown hand phase index {phase_index}")
    return {"source": _SOURCES[source_index].value, "phase": _PHASES[phase_index].value,
            "grip_force": grip_force}


def _summarise(exc: ValidationError) -> str:
    parts = []
    for err in exc.errors()[:5]:
        where = ".".join(str(p) for p in err.get("loc", ()))
        parts.append(f"{where}: {err.get('msg', 'invalid')}")
    more = exc.error_count() - len(parts)
    return "; ".join(parts) + (f" (+{more} more)" if more > 0 else "")
