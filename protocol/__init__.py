"""Tandem's operator wire protocol: messages, limits, close codes and the one codec.

Depends on the standard library, pydantic and numpy only, so every client (bridges, the browser
page's server side, simulated operators) can use it without pulling the simulator in.
"""

from protocol.codec import decode, encode, encode_binary, encode_json
from protocol.errors import (
    DecodeError,
    MessageTooLarge,
    ProtocolError,
    UnknownMessageType,
    ValidationFailed,
)
from protocol.limits import CloseCode, Limits
from protocol.messages import (
    Alignment,
    ClientMessage,
    ControllerInput,
    ControlSource,
    DeviceInfo,
    ErrorMessage,
    Event,
    HandInput,
    Hello,
    Intent,
    IntentKind,
    Ping,
    Pong,
    Pose,
    ServerMessage,
    State,
    Welcome,
)
from protocol.version import PROTOCOL_VERSION, SUPPORTED_VERSIONS

__all__ = [
    "PROTOCOL_VERSION",
    "SUPPORTED_VERSIONS",
    "Alignment",
    "ClientMessage",
    "CloseCode",
    "ControlSource",
    "ControllerInput",
    "DecodeError",
    "DeviceInfo",
    "ErrorMessage",
    "Event",
    "HandInput",
    "Hello",
    "Intent",
    "IntentKind",
    "Limits",
    "MessageTooLarge",
    "Ping",
    "Pong",
    "Pose",
    "ProtocolError",
    "ServerMessage",
    "State",
    "UnknownMessageType",
    "ValidationFailed",
    "Welcome",
    "decode",
    "encode",
    "encode_binary",
    "encode_json",
]
