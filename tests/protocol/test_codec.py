"""Codec round trips and the closed error set, without sockets."""

from __future__ import annotations

import json
import math

import pytest

from protocol import (
    ControllerInput,
    DecodeError,
    ErrorMessage,
    Event,
    HandInput,
    HandStatus,
    Hello,
    Intent,
    IntentKind,
    MessageTooLarge,
    Pose,
    State,
    UnknownMessageType,
    ValidationFailed,
    decode,
    encode,
    encode_binary,
    encode_json,
)
from protocol.hand import NUM_HAND_KEYPOINTS
from protocol.vocabulary import ControlSource, HandPhase


def _hand(seq: int = 7) -> HandInput:
    keypoints = [[0.01 * i, -0.02 * i, 0.005 * i] for i in range(NUM_HAND_KEYPOINTS)]
    return HandInput(seq=seq, t=123.25, wrist=Pose(p=[0.1, 1.2, -0.3], q=[0.5, 0.5, 0.5, 0.5]),
                     keypoints=keypoints, confidence=0.8, pinch=0.25, handedness="left")


def _state() -> State:
    return State(
        seq=3, t=10.5, step=42, episode=2, sim_time=2.1, qpos=[0.1 * i for i in range(13)],
        ee_pose=Pose(p=[0.4, 0.0, 0.3], q=[0.0, 1.0, 0.0, 0.0]),
        objects={"cube": Pose(p=[0.5, 0.1, 0.02]), "box": Pose(p=[0.3, -0.2, 0.0])},
        control={"source": "policy:grasp", "trigger": "switcher"}, switch_prob=0.93,
        clutch=True, timing={"loop_overruns": 4, "input_age_ms": 12.5, "latency_ms": 31.0},
        echo_seq=99, echo_t=1234.5,
    )


def _copilot_state() -> State:
    """A state of the copilot: the hand policy's hand, holding with 12.5 N."""
    return State.model_validate({
        **_state().model_dump(), "switch_prob": None,
        "control": {"source": "human", "trigger": "manual"},
        "hand": HandStatus(source=ControlSource.POLICY_HAND, phase=HandPhase.HOLDING,
                           grip_force=12.5).model_dump()})


def _close(a: object, b: object) -> None:
    """Compare dumped messages allowing float32 rounding."""
    if isinstance(a, float) and isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-6, abs_tol=1e-6), (a, b)
    elif isinstance(a, dict) and isinstance(b, dict):
        assert a.keys() == b.keys()
        for key in a:
            _close(a[key], b[key])
    elif isinstance(a, list) and isinstance(b, list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _close(x, y)
    else:
        assert a == b


@pytest.mark.parametrize("message", [
    _hand(),
    _state(),
    _copilot_state(),
    ControllerInput(seq=1, t=0.5, pose=Pose(p=[1, 2, 3], q=[0, 0, 1, 0]), trigger=0.3, grip=1.0,
                    buttons=["a", "thumbstick"]),
    Hello(v=1, seq=0, t=0.0, session_id="s1", token="secret", client="test"),
    Intent(seq=5, t=1.0, intent=IntentKind.REQUEST_GRASP),
    Event(seq=1, t=2.0, kind="episode_end", episode=1, data={"outcome": "success"}),
    ErrorMessage(seq=1, t=2.0, code="invalid", message="bad", ref_seq=3),
])
def test_json_and_binary_round_trip(message: object) -> None:
    assert decode(encode_json(message)) == message
    _close(decode(encode_binary(message)).model_dump(), message.model_dump())


def test_binary_is_compact_for_high_rate_messages() -> None:
    for message in (_hand(), _state()):
        assert len(encode_binary(message)) < 0.7 * len(encode_json(message).encode())


def test_encode_picks_text_or_bytes() -> None:
    assert isinstance(encode(_hand()), str)
    assert isinstance(encode(_hand(), binary=True), bytes)


def test_quaternions_are_normalised_and_garbage_refused() -> None:
    assert Pose(p=[0, 0, 0], q=[1.01, 0, 0, 0]).q == [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(ValueError):
        Pose(p=[0, 0, 0], q=[0, 0, 0, 0])


@pytest.mark.parametrize("raw, error", [
    ("not json", DecodeError),
    ("[1, 2]", DecodeError),
    ('{"seq": 1}', DecodeError),
    ('{"type": "teleport"}', UnknownMessageType),
    ('{"type": "ping", "seq": 1}', ValidationFailed),
    ('{"type": "ping", "seq": 1, "t": NaN}', DecodeError),
    ('{"type": "ping", "seq": 1, "t": 1e400}', ValidationFailed),
    ('{"type": "controller", "seq": 1, "t": 0, "pose": {"p": [0, 0, 0]}, "trigger": 2}',
     ValidationFailed),
    ('{"type": "ping", "seq": 1, "t": 0, "extra": true}', ValidationFailed),
    ("[" * 100000 + "]" * 100000, DecodeError),
    (b"", DecodeError),
    (b"X\x01\x00{}", DecodeError),
    (b"T\x09\x00{}", DecodeError),
    (b"T\x01\x07", UnknownMessageType),
    (b"T\x01\x02\x00\x01", DecodeError),
    (b"T\x01\x00\xff\xfe", DecodeError),
])
def test_bad_input_raises_only_protocol_errors(raw: str | bytes, error: type) -> None:
    with pytest.raises(error):
        decode(raw, max_bytes=10**6)


def test_binary_trailing_bytes_are_refused() -> None:
    with pytest.raises(DecodeError, match="trailing"):
        decode(encode_binary(_hand()) + b"\x00")
    with pytest.raises(DecodeError, match="trailing"):
        decode(encode_binary(_copilot_state()) + b"\x00")


def test_the_hand_block_follows_the_state_only_when_a_hand_policy_drives() -> None:
    state = _copilot_state()
    plain = encode_binary(state.model_copy(update={"hand": None}))
    copilot = encode_binary(state)
    assert len(copilot) == len(plain) + 6  # source u8, phase u8, grip_force f32
    assert decode(plain).hand is None  # every other state keeps its layout
    hand = decode(copilot).hand
    assert hand is not None and (hand.source, hand.phase, hand.grip_force) == (
        "policy:hand", "holding", 12.5)
    with pytest.raises(DecodeError, match="truncated"):  # a partial block is no block
        decode(copilot[:-2])
    for offset, what in ((6, "hand source"), (5, "hand phase")):
        broken = bytearray(copilot)
        broken[-offset] = 200
        with pytest.raises(DecodeError, match=f"unknown {what} index 200"):
            decode(bytes(broken))


def test_nan_smuggled_into_a_required_binary_field_is_refused() -> None:
    raw = bytearray(encode_binary(ControllerInput(seq=1, t=0, pose=Pose(p=[0, 0, 0]))))
    raw[3 + 8 + 8:3 + 8 + 8 + 4] = b"\x00\x00\xc0\x7f"  # float32 NaN into pose.p[0]
    with pytest.raises(ValidationFailed):
        decode(bytes(raw))


def test_size_limit_applies_before_parsing() -> None:
    big = json.dumps({"type": "ping", "seq": 1, "t": 0, "pad": "x" * 100})
    with pytest.raises(MessageTooLarge):
        decode(big, max_bytes=50)


def test_direction_filter() -> None:
    ping = '{"type": "ping", "seq": 1, "t": 0}'
    assert decode(ping, expect="client").type == "ping"
    with pytest.raises(UnknownMessageType):
        decode(ping, expect="server")
    with pytest.raises(UnknownMessageType):
        decode(encode_json(_state()), expect="client")


def test_binary_encoding_refuses_values_beyond_float32() -> None:
    with pytest.raises(ValidationFailed):
        encode_binary(ControllerInput(seq=1, t=0, pose=Pose(p=[1e300, 0, 0])))
