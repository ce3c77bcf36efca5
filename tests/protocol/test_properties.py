"""Property tests driven by the message models themselves.

Valid messages are generated from each pydantic model's own fields and constraints (type, bounds,
lengths, literals, enums, nesting), so a field added to `protocol/messages.py` is covered without
touching this file. Every valid message must round-trip through both encodings; every fault class
docs/protocol.md names must raise the documented error (whose ``code`` is what the server sends in
its ``error`` reply):

- ``invalid``: a field of the wrong JSON type, missing, unknown, too long or short, out of range,
  or a number beyond float64 (``1e400``); NaN in a required binary float;
- ``malformed``: a NaN/Infinity token, a lone-surrogate escape, bytes that are not UTF-8,
  truncation, trailing bytes, a binary flag byte other than 0/1, a ``type`` that is no string;
- ``unknown_type``: a type nobody or only the other side sends;
- ``too_large``: a frame above the byte limit.

Deterministic (``derandomize``, no example database) and bounded: a few seconds in all.
"""

from __future__ import annotations

import enum
import json
import math
import struct
import types
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import annotated_types as at
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import to_jsonable_python

from protocol import (
    DecodeError,
    MessageTooLarge,
    Pose,
    ProtocolError,
    UnknownMessageType,
    ValidationFailed,
    decode,
    encode_binary,
    encode_json,
)
from protocol.messages import (
    ControllerInput,
    DeviceInfo,
    ErrorMessage,
    Event,
    HandInput,
    Hello,
    Intent,
    Ping,
    Pong,
    Rewind,
    State,
    Welcome,
)

CLIENT_MODELS: tuple[type[BaseModel], ...] = (Hello, DeviceInfo, ControllerInput, HandInput,
                                               Intent, Rewind, Ping)
SERVER_MODELS: tuple[type[BaseModel], ...] = (Welcome, State, Event, ErrorMessage, Pong)
MODELS = CLIENT_MODELS + SERVER_MODELS

PROPERTY = settings(max_examples=60, derandomize=True, database=None, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.large_base_example])

_FLOAT_SPAN = 1e30  # unbounded floats stay inside float32 range, so binary can carry them

# --------------------------------------------------------------------------- reading the models


def _flatten(tp: Any, meta: tuple = ()) -> tuple[Any, tuple]:
    """(bare type, constraints) of a possibly ``Annotated`` type."""
    if get_origin(tp) is Annotated:
        base, *extra = get_args(tp)
        inner: list[Any] = []
        for item in extra:
            inner.extend(item.metadata if isinstance(item, FieldInfo) else [item])
        return _flatten(base, (*inner, *meta))
    return tp, tuple(meta)


def _is_union(tp: Any) -> bool:
    return get_origin(tp) in (Union, types.UnionType)


def _is_model(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, BaseModel)


def _is_enum(tp: Any) -> bool:
    return isinstance(tp, type) and issubclass(tp, enum.Enum)


def _constraint(meta: tuple, kind: type, attr: str) -> Any:
    return next((getattr(m, attr) for m in meta if isinstance(m, kind)), None)


ALL_CATEGORIES = frozenset({"null", "bool", "int", "float", "str", "array", "object"})


def category(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "bool"
    if isinstance(value, int):
        return "int"
    if isinstance(value, float):
        return "float"
    if isinstance(value, str):
        return "str"
    return "array" if isinstance(value, list) else "object"


def allowed_categories(tp: Any) -> frozenset[str]:
    """The JSON types a field of type `tp` accepts in strict mode."""
    tp, _ = _flatten(tp)
    if tp is Any:
        return ALL_CATEGORIES
    if _is_union(tp):
        return frozenset().union(*(allowed_categories(a) for a in get_args(tp)))
    if tp is type(None):
        return frozenset({"null"})
    if get_origin(tp) is Literal:
        return frozenset(category(a) for a in get_args(tp))
    if _is_enum(tp) or tp is str:
        return frozenset({"str"})
    if tp is bool:
        return frozenset({"bool"})
    if tp is int:
        return frozenset({"int"})
    if tp is float:
        return frozenset({"int", "float"})  # JSON has one number type
    if get_origin(tp) is list:
        return frozenset({"array"})
    return frozenset({"object"})  # dicts and models


# --------------------------------------------------------------------------- valid messages

_json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**70), 2**70)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=10),
    lambda children: st.lists(children, max_size=3)
    | st.dictionaries(st.text(max_size=6), children, max_size=3),
    max_leaves=10,
)


@st.composite
def _poses(draw: st.DrawFn) -> Pose:
    p = draw(st.lists(st.floats(-10.0, 10.0), min_size=3, max_size=3))
    q = draw(st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
        lambda v: math.sqrt(sum(c * c for c in v)) > 0.1))
    norm = math.sqrt(sum(c * c for c in q)) / draw(st.floats(0.92, 1.08))  # near-unit: renormalised
    return Pose(p=p, q=[c / norm for c in q])


_OVERRIDES: dict[Any, st.SearchStrategy[Any]] = {Pose: _poses()}
"""Models whose validators need more than their field types say (a Pose's near-unit quaternion)."""


def values(tp: Any, meta: tuple = ()) -> st.SearchStrategy[Any]:
    """Valid values of a field of type `tp` with constraints `meta`."""
    tp, meta = _flatten(tp, meta)
    if tp in _OVERRIDES:
        return _OVERRIDES[tp]
    if tp is Any:
        return _json_values
    if _is_union(tp):
        return st.one_of(*(values(a, meta) for a in get_args(tp)))
    if tp is type(None):
        return st.none()
    if get_origin(tp) is Literal:
        return st.sampled_from(get_args(tp))
    if _is_enum(tp):
        return st.sampled_from(list(tp))
    if _is_model(tp):
        return messages(tp)
    if tp is bool:
        return st.booleans()
    if tp is int:
        lo = _constraint(meta, at.Ge, "ge")
        hi = _constraint(meta, at.Le, "le")
        return st.integers(-(2**63) if lo is None else lo, 2**63 - 1 if hi is None else hi)
    if tp is float:
        gt, ge = _constraint(meta, at.Gt, "gt"), _constraint(meta, at.Ge, "ge")
        le = _constraint(meta, at.Le, "le")
        lo = gt if gt is not None else ge
        return st.floats(-_FLOAT_SPAN if lo is None else lo, _FLOAT_SPAN if le is None else le,
                         exclude_min=gt is not None, allow_nan=False, allow_infinity=False)
    if tp is str:
        return st.text(min_size=_constraint(meta, at.MinLen, "min_length") or 0,
                       max_size=_constraint(meta, at.MaxLen, "max_length") or 20)
    if get_origin(tp) is list:
        (item,) = get_args(tp)
        return st.lists(values(item), min_size=_constraint(meta, at.MinLen, "min_length") or 0,
                        max_size=_constraint(meta, at.MaxLen, "max_length") or 4)
    if get_origin(tp) is dict:
        key, item = get_args(tp)
        return st.dictionaries(values(key), values(item), max_size=3)
    raise TypeError(f"no strategy for {tp!r}: teach tests/protocol/test_properties.py about it")


def messages(model: type[BaseModel]) -> st.SearchStrategy[BaseModel]:
    """Valid instances of `model`, built from its fields (optional ones sometimes left out)."""
    required, optional = {}, {}
    for name, field in model.model_fields.items():
        strategy = values(field.annotation, tuple(field.metadata))
        (required if field.is_required() else optional)[name] = strategy
    return st.fixed_dictionaries(required, optional=optional).map(lambda kw: model(**kw))


any_message = st.sampled_from(MODELS).flatmap(messages)


def _direction(message: BaseModel) -> str:
    return "client" if isinstance(message, CLIENT_MODELS) else "server"


def _close(a: Any, b: Any, rel: float, path: str = "") -> None:
    if isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=rel, abs_tol=1e-37), (path, a, b)
    elif isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys(), path
        for key in a:
            _close(a[key], b[key], rel, f"{path}.{key}")
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _close(x, y, rel, f"{path}[{i}]")
    else:
        assert a == b and type(a) is type(b), (path, a, b)


# --------------------------------------------------------------------------- round trips


@PROPERTY
@given(any_message)
def test_every_valid_message_round_trips_through_json(message: BaseModel) -> None:
    back = decode(encode_json(message), expect=_direction(message))
    assert type(back) is type(message)
    _close(back.model_dump(), message.model_dump(), rel=1e-12)  # a Pose's q is renormalised


@PROPERTY
@given(any_message)
def test_every_valid_message_round_trips_through_binary(message: BaseModel) -> None:
    back = decode(encode_binary(message), expect=_direction(message))
    assert type(back) is type(message)
    _close(back.model_dump(), message.model_dump(), rel=1e-6)  # float32 in the fixed layouts


# --------------------------------------------------------------------------- where faults go


@dataclass(frozen=True)
class Slot:
    """One value in a dumped message: where it is, its type, and the model owning it."""

    path: tuple[str | int, ...]
    declared: Any  # the field's type, e.g. ``str | None``
    tp: Any  # the member of `declared` the value is (``NoneType`` for a null), bare
    meta: tuple
    owner: type[BaseModel] | None  # the model whose field this is (None: a list item/dict value)
    required: bool


def slots(model: type[BaseModel], dumped: dict, path: tuple = ()) -> Iterator[Slot]:
    for name, field in model.model_fields.items():
        if name in dumped:
            yield from _slot_tree(path + (name,), field.annotation, tuple(field.metadata),
                                  dumped[name], model, field.is_required())


def _slot_tree(path: tuple, tp: Any, meta: tuple, value: Any, owner: type[BaseModel] | None,
               required: bool) -> Iterator[Slot]:
    declared = tp
    tp, meta = _flatten(tp, meta)
    if _is_union(tp):  # the member this value is an instance of
        members = [a for a in get_args(tp) if category(value) in allowed_categories(a)]
        tp = members[0] if members else tp
        tp, meta = _flatten(tp, meta)
    yield Slot(path, declared, tp, meta, owner, required)
    if _is_model(tp) and isinstance(value, dict):
        yield from slots(tp, value, path)
    elif get_origin(tp) is list and isinstance(value, list):
        (item,) = get_args(tp)
        for i, element in enumerate(value):
            yield from _slot_tree(path + (i,), item, (), element, None, True)
    elif get_origin(tp) is dict and isinstance(value, dict):
        _, item = get_args(tp)
        for key, element in value.items():
            yield from _slot_tree(path + (key,), item, (), element, None, True)


def _replace(obj: Any, path: tuple, value: Any) -> Any:
    if not path:
        return value
    head, rest = path[0], path[1:]
    if isinstance(obj, list):
        return [_replace(v, rest, value) if i == head else v for i, v in enumerate(obj)]
    return {k: (_replace(v, rest, value) if k == head else v) for k, v in obj.items()}


def _delete(obj: dict, path: tuple) -> dict:
    parent = path[:-1]
    inner = obj
    for key in parent:
        inner = inner[key]
    trimmed = {k: v for k, v in inner.items() if k != path[-1]}
    return _replace(obj, parent, trimmed)


def _at(obj: Any, path: tuple) -> Any:
    for key in path:
        obj = obj[key]
    return obj


def _wrong_values(kind: str) -> st.SearchStrategy[Any]:
    return {
        "null": st.none(),
        "bool": st.booleans(),
        "int": st.integers(-(2**40), 2**40),
        "float": st.floats(allow_nan=False, allow_infinity=False).filter(
            lambda v: not v.is_integer()) | st.just(1.0),  # 1.0 is a float, not an int
        "str": st.text(max_size=8) | st.integers().map(str) | st.just("true"),
        "array": st.lists(st.integers(0, 3), max_size=3),
        "object": st.just({"a": 1}),
    }[kind]


def _json_and_kind0(obj: dict) -> list[str | bytes]:
    """The same JSON as a text frame and as a binary kind-0 frame."""
    text = json.dumps(obj)
    return [text, b"T\x01\x00" + text.encode()]


def _raises(frame: str | bytes, error: type[ProtocolError], code: str,
            expect: str | None = None) -> None:
    with pytest.raises(error) as caught:
        decode(frame, expect=expect)  # type: ignore[arg-type]
    assert caught.value.code == code


def _dump(message: BaseModel) -> dict:
    return message.model_dump(mode="json")


def _choose(draw: st.DrawFn, candidates: list[Slot]) -> Slot | None:
    return draw(st.sampled_from(candidates)) if candidates else None


@PROPERTY
@given(any_message, st.data())
def test_a_field_of_the_wrong_type_is_invalid_in_both_encodings(message: BaseModel,
                                                                  data: st.DataObject) -> None:
    dumped = _dump(message)
    candidates = [s for s in slots(type(message), dumped)
                  if s.path != ("type",) and allowed_categories(s.declared) != ALL_CATEGORIES]
    slot = _choose(data.draw, candidates)
    if slot is None:
        return
    kind = data.draw(st.sampled_from(sorted(ALL_CATEGORIES - allowed_categories(slot.declared))))
    wrong = data.draw(_wrong_values(kind))
    for frame in _json_and_kind0(_replace(dumped, slot.path, wrong)):
        _raises(frame, ValidationFailed, "invalid")


@pytest.mark.parametrize(("model", "field", "value"), [
    (Ping, "seq", "5"), (Ping, "t", "1"), (Ping, "seq", True), (Ping, "seq", 5.0),
    (ControllerInput, "grip", True), (ControllerInput, "trigger", "0.5"),
    (Hello, "v", "1"), (Hello, "v", True), (Hello, "binary", 1), (Hello, "binary", "true"),
    (HandInput, "confidence", False), (Intent, "intent", 1), (DeviceInfo, "rate_hz", "30"),
    (Rewind, "seconds", "1"), (Rewind, "seconds", True), (Rewind, "episode", 1.0),
])
def test_the_reviewed_coercions_are_refused(model: type[BaseModel], field: str, value: Any
                                            ) -> None:
    base = {Ping: Ping(seq=1, t=0.0), Hello: Hello(v=1, seq=0, t=0.0, session_id="s"),
            ControllerInput: ControllerInput(seq=1, t=0.0, pose=Pose(p=[0, 0, 0])),
            HandInput: HandInput(seq=1, t=0.0, wrist=Pose(p=[0, 0, 0]),
                                 keypoints=[[0.0, 0.0, 0.0]] * 21),
            Intent: Intent(seq=1, t=0.0, intent="reset"),
            Rewind: Rewind(seq=1, t=0.0, seconds=2.0),
            DeviceInfo: DeviceInfo(seq=1, t=0.0, kind="sim")}[model]
    for frame in _json_and_kind0({**_dump(base), field: value}):
        _raises(frame, ValidationFailed, "invalid")
    # ... and an integer where a float is expected is not a wrong type.
    assert decode('{"type": "ping", "seq": 1, "t": 1}').t == 1.0


@PROPERTY
@given(any_message, st.data())
def test_a_missing_required_field_is_invalid(message: BaseModel, data: st.DataObject) -> None:
    dumped = _dump(message)
    slot = _choose(data.draw, [s for s in slots(type(message), dumped)
                               if s.owner is not None and s.required and s.path != ("type",)])
    if slot is None:
        return
    for frame in _json_and_kind0(_delete(dumped, slot.path)):
        _raises(frame, ValidationFailed, "invalid")


@PROPERTY
@given(any_message, st.data())
def test_an_unknown_field_is_invalid_at_any_depth(message: BaseModel, data: st.DataObject
                                                  ) -> None:
    dumped = _dump(message)
    objects = [((), type(message))] + [(s.path, s.tp) for s in slots(type(message), dumped)
                                       if _is_model(s.tp)]
    path, model = data.draw(st.sampled_from(objects))
    key = data.draw(st.text(max_size=8).filter(lambda k: k not in model.model_fields))
    target = {**_at(dumped, path), key: data.draw(_json_values)}
    for frame in _json_and_kind0(_replace(dumped, path, target)):
        _raises(frame, ValidationFailed, "invalid")


@PROPERTY
@given(any_message, st.data())
def test_a_string_or_array_of_the_wrong_length_is_invalid(message: BaseModel,
                                                           data: st.DataObject) -> None:
    dumped = _dump(message)
    candidates = [s for s in slots(type(message), dumped)
                  if (s.tp is str or get_origin(s.tp) is list)
                  and (_constraint(s.meta, at.MaxLen, "max_length") is not None
                       or (_constraint(s.meta, at.MinLen, "min_length") or 0) > 0)]
    slot = _choose(data.draw, candidates)
    if slot is None:
        return
    low = _constraint(slot.meta, at.MinLen, "min_length") or 0
    high = _constraint(slot.meta, at.MaxLen, "max_length")
    lengths = ([high + 1, high + 7] if high is not None else []) + ([low - 1] if low > 0 else [])
    length = data.draw(st.sampled_from(lengths))
    if slot.tp is str:
        wrong: Any = data.draw(st.text(min_size=length, max_size=length))
    else:
        (item,) = get_args(slot.tp)
        wrong = to_jsonable_python(data.draw(st.lists(values(item), min_size=length,
                                                      max_size=length)))
    for frame in _json_and_kind0(_replace(dumped, slot.path, wrong)):
        _raises(frame, ValidationFailed, "invalid")


@PROPERTY
@given(any_message, st.data())
def test_a_number_out_of_range_is_invalid(message: BaseModel, data: st.DataObject) -> None:
    dumped = _dump(message)
    outside: list[tuple[Slot, Any]] = []
    for s in slots(type(message), dumped):
        if s.tp not in (int, float):
            continue
        step = 1 if s.tp is int else 1e-3
        for kind, attr, sign in ((at.Ge, "ge", -1), (at.Le, "le", 1), (at.Gt, "gt", 0)):
            bound = _constraint(s.meta, kind, attr)
            if bound is not None:
                outside.append((s, bound + sign * step))
    if not outside:
        return
    slot, value = data.draw(st.sampled_from(outside))
    for frame in _json_and_kind0(_replace(dumped, slot.path, value)):
        _raises(frame, ValidationFailed, "invalid")


def _float_slots(message: BaseModel) -> list[Slot]:
    return [s for s in slots(type(message), _dump(message)) if s.tp is float]


_MARK = "@@mark@@"


@PROPERTY
@given(any_message, st.data())
def test_non_finite_numbers_are_refused(message: BaseModel, data: st.DataObject) -> None:
    candidates = _float_slots(message)
    slot = _choose(data.draw, candidates)
    if slot is None:
        return
    text = json.dumps(_replace(_dump(message), slot.path, _MARK))
    for token in ("NaN", "Infinity", "-Infinity"):  # not JSON at all
        _raises(text.replace(f'"{_MARK}"', token), DecodeError, "malformed")
    for number in ("1e400", "-1e400"):  # JSON, but no finite float
        _raises(text.replace(f'"{_MARK}"', number), ValidationFailed, "invalid")


@PROPERTY
@given(any_message, st.data())
def test_strings_that_are_not_unicode_are_malformed(message: BaseModel, data: st.DataObject
                                                     ) -> None:
    dumped = _dump(message)
    strings = [s for s in slots(type(message), dumped) if s.tp is str]
    slot = _choose(data.draw, strings)
    if slot is not None:
        surrogate = data.draw(st.sampled_from(["\ud800", "\udfff", "a\udbffb"]))
        for frame in _json_and_kind0(_replace(dumped, slot.path, surrogate)):
            _raises(frame, DecodeError, "malformed")  # a lone-surrogate escape
    body = bytearray(encode_json(message).encode())
    body[data.draw(st.integers(0, len(body) - 1))] = 0xFF  # never valid in UTF-8
    _raises(b"T\x01\x00" + bytes(body), DecodeError, "malformed")


@PROPERTY
@given(any_message, st.data())
def test_truncated_frames_are_malformed(message: BaseModel, data: st.DataObject) -> None:
    for frame in (encode_json(message), encode_binary(message)):
        cut = data.draw(st.integers(0, len(frame) - 1))
        _raises(frame[:cut], DecodeError, "malformed")


@PROPERTY
@given(any_message, st.sampled_from(["x", "}", " {}"]))
def test_trailing_data_is_malformed(message: BaseModel, tail: str) -> None:
    _raises(encode_json(message) + tail, DecodeError, "malformed")
    _raises(encode_binary(message) + tail.encode(), DecodeError, "malformed")


@PROPERTY
@given(any_message)
def test_a_frame_over_the_byte_limit_is_too_large(message: BaseModel) -> None:
    for frame in (encode_json(message), encode_binary(message)):
        size = len(frame.encode()) if isinstance(frame, str) else len(frame)
        with pytest.raises(MessageTooLarge) as caught:
            decode(frame, max_bytes=size - 1)
        assert caught.value.code == "too_large"
        assert decode(frame, max_bytes=size) is not None


@PROPERTY
@given(any_message)
def test_a_message_from_the_other_side_is_an_unknown_type(message: BaseModel) -> None:
    other = "server" if _direction(message) == "client" else "client"
    for frame in (encode_json(message), encode_binary(message)):
        _raises(frame, UnknownMessageType, "unknown_type", expect=other)


@PROPERTY
@given(any_message, st.none() | st.integers() | st.booleans() | st.lists(st.text(max_size=3)),
       st.text(max_size=12))
def test_type_is_a_known_string_or_the_frame_is_refused(message: BaseModel, not_a_string: Any,
                                                         unknown: str) -> None:
    dumped = _dump(message)
    for frame in _json_and_kind0({**dumped, "type": not_a_string}):
        _raises(frame, DecodeError, "malformed")
    for frame in _json_and_kind0({k: v for k, v in dumped.items() if k != "type"}):
        _raises(frame, DecodeError, "malformed")
    if unknown not in {m.model_fields["type"].default for m in MODELS}:
        for frame in _json_and_kind0({**dumped, "type": unknown}):
            _raises(frame, UnknownMessageType, "unknown_type")


@PROPERTY
@given(st.sampled_from([m for m in MODELS if m not in (ControllerInput, HandInput, State)])
       .flatmap(messages))
def test_json_only_messages_travel_as_kind_0(message: BaseModel) -> None:
    assert encode_binary(message)[:3] == b"T\x01\x00"


# --------------------------------------------------------------------------- binary-only faults


@PROPERTY
@given(messages(HandInput), st.integers(2, 255))
def test_a_hand_flag_byte_other_than_0_or_1_is_malformed(message: HandInput, value: int) -> None:
    frame = bytearray(encode_binary(message))
    frame[-1] = value  # handedness, the layout's last byte
    _raises(bytes(frame), DecodeError, "malformed")


@PROPERTY
@given(messages(State), st.integers(2, 255))
def test_a_state_clutch_byte_other_than_0_or_1_is_malformed(message: State, value: int) -> None:
    frame = bytearray(encode_binary(message))
    hand = struct.calcsize("<BBf") if message.hand is not None else 0  # after the tail
    clutch = len(frame) - hand - struct.calcsize("<fBIffqd") + struct.calcsize("<f")
    frame[clutch] = value
    _raises(bytes(frame), DecodeError, "malformed", expect="server")


@PROPERTY
@given(messages(ControllerInput).filter(lambda m: any(m.buttons)), st.data())
def test_a_binary_string_that_is_not_utf8_is_malformed(message: ControllerInput,
                                                        data: st.DataObject) -> None:
    frame = bytearray(encode_binary(message))
    strings = struct.calcsize("<BBB") + struct.calcsize("<Qd7fff") + 1  # after n_buttons
    length = frame[strings]
    if length == 0:  # the first button is empty: pick the next non-empty one
        while frame[strings] == 0:
            strings += 1
        length = frame[strings]
    frame[strings + 1 + data.draw(st.integers(0, length - 1))] = 0xFF
    _raises(bytes(frame), DecodeError, "malformed")


@PROPERTY
@given(messages(ControllerInput), st.integers(0, 6))
def test_nan_in_a_required_binary_float_is_invalid(message: ControllerInput, index: int) -> None:
    frame = bytearray(encode_binary(message))
    offset = 3 + 8 + 8 + 4 * index  # pose.p and pose.q, float32 each
    frame[offset:offset + 4] = struct.pack("<f", math.nan)
    _raises(bytes(frame), ValidationFailed, "invalid")


def test_every_model_is_generated() -> None:
    """A message type added to the protocol must be added here too (so its faults get tested)."""
    from protocol.messages import MESSAGE_TYPES

    assert {m.model_fields["type"].default for m in MODELS} == MESSAGE_TYPES
