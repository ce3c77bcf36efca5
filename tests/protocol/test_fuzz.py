"""Whatever bytes arrive, decode raises a ProtocolError or returns a message — nothing else escapes.

Deterministic (``derandomize``, no example database) so that CI runs the same examples every time;
tests/protocol/test_properties.py checks WHICH error each class of fault gets.
"""

from __future__ import annotations

import json

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol import ControllerInput, Pose, ProtocolError, decode, encode_binary, encode_json
from protocol.messages import MESSAGE_TYPES

_json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=20),
    lambda children: (st.lists(children, max_size=5)
                      | st.dictionaries(st.text(max_size=8), children, max_size=5)),
    max_leaves=30,
)


def _decode_or_protocol_error(data: str | bytes) -> None:
    for expect in (None, "client", "server"):
        try:
            decode(data, expect=expect)
        except ProtocolError:
            pass


@settings(max_examples=400, suppress_health_check=[HealthCheck.too_slow], deadline=None,
          derandomize=True, database=None)
@given(st.binary(max_size=512))
def test_random_bytes(data: bytes) -> None:
    _decode_or_protocol_error(data)
    _decode_or_protocol_error(b"T\x01" + data)


@settings(max_examples=400, deadline=None, derandomize=True, database=None)
@given(st.sampled_from(sorted(MESSAGE_TYPES)),
       st.dictionaries(st.text(max_size=10), _json_values, max_size=8))
def test_random_json_objects_of_every_type(kind: str, fields: dict) -> None:
    fields["type"] = kind
    _decode_or_protocol_error(json.dumps(fields))
    _decode_or_protocol_error(b"T\x01\x00" + json.dumps(fields).encode())


@settings(max_examples=300, deadline=None, derandomize=True, database=None)
@given(st.integers(min_value=0, max_value=200), st.integers(min_value=0, max_value=255))
def test_single_byte_corruption_of_valid_frames(position: int, value: int) -> None:
    message = ControllerInput(seq=5, t=1.0, pose=Pose(p=[0.1, 0.2, 0.3]), trigger=0.5,
                              buttons=["a"])
    for frame in (encode_binary(message), encode_json(message).encode()):
        corrupted = bytearray(frame)
        corrupted[position % len(corrupted)] = value
        _decode_or_protocol_error(bytes(corrupted))
        _decode_or_protocol_error(bytes(corrupted[: position % len(corrupted)]))
